"""The generated pages of the documentation site, one module per page kind (docs/hooks.py calls
them; tests/test_docs.py checks them). Plain functions: no MkDocs import."""
