/* Tutorial: the generated C of the shipped planar2_load arm, called from a plain C program.
 * Build (docs/tutorials/calling_code.py does this):
 *   gcc -O2 -std=c99 -I generated/planar2_load planar2_tau.c \
 *       generated/planar2_load/planar2_load_dynamics.c -o planar2_tau -lm
 * Prints tau = Y theta and tau from the parameter-contracted function at one state. */
#include <stdio.h>

#include "planar2_load_dynamics.h"

int main(void) {
    const double q[PLANAR2_LOAD_N] = {0.3, -0.5};
    const double qd[PLANAR2_LOAD_N] = {1.0, 0.5};
    const double qdd[PLANAR2_LOAD_N] = {-2.0, 3.0};
    double Y[PLANAR2_LOAD_N * PLANAR2_LOAD_N_THETA]; /* column-major, n x r */
    double tau[PLANAR2_LOAD_N];
    if (planar2_load_Y_eval(q, qd, qdd, Y) != 0) return 1;
    if (planar2_load_tau_eval(q, qd, qdd, PLANAR2_LOAD_THETA, tau) != 0) return 1;
    for (int i = 0; i < PLANAR2_LOAD_N; ++i) {
        double y_theta = 0.0;
        for (int k = 0; k < PLANAR2_LOAD_N_THETA; ++k)
            y_theta += Y[i + PLANAR2_LOAD_N * k] * PLANAR2_LOAD_THETA[k];
        printf("%.17g %.17g\n", y_theta, tau[i]);
    }
    return 0;
}
