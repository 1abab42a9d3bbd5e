/*
 * paper_step.c: a straightforward hand-written C of one sample of the paper example's
 * controller (H. Li 2025, eq. 3, 14, 16, 19, 23; example eq. 21-22), the yardstick of
 * benchmarks/perf.py. Written from the equations, not from cfgen's output; the same
 * equations, forward Euler and dt = 1 ms as the generated `paper_step`, without its runtime
 * guard (no input, gain or finiteness checks: the equations only).
 *
 * Double by default; compile with -DPAPER_HW_FLOAT for float. API (as the generated one):
 *     paper_hw_state s;  paper_hw_init(&s);
 *     paper_hw_step(&s, x, y_r, &u);   u from the state before the update, then s advanced by dt
 */
#include <math.h>

#include "paper_step.h"

#ifdef PAPER_HW_FLOAT
#define EXP expf
#else
#define EXP exp
#endif
#define R(v) ((hw_real)(v))   /* a constant in the chosen precision */

#define N 2            /* plant order */
#define NODES 30       /* RBF nodes, centers evenly spaced on [-3, 3] in every coordinate */
#define DT R(0.001)    /* sample time, s */

/* parameters of the example */
#define BETA R(50.0)
#define GAMMA R(2.0)
#define A R(3.0)
#define B R(3.0)
#define C R(5.0)
#define EPS R(1.0)
#define SIGMA R(0.1)
#define H R(20.0)
#define WIDTH R(3.0)

static const hw_real K[N] = { R(5.0), R(20.0) };

/* RBF centers mu_j = -3 + 6 j / (NODES - 1), the same value in every coordinate */
#define MU(j) R(-3.0 + 6.0 * (j) / (NODES - 1))
static const hw_real MU_TABLE[NODES] = {
    MU(0), MU(1), MU(2), MU(3), MU(4), MU(5), MU(6), MU(7), MU(8), MU(9),
    MU(10), MU(11), MU(12), MU(13), MU(14), MU(15), MU(16), MU(17), MU(18), MU(19),
    MU(20), MU(21), MU(22), MU(23), MU(24), MU(25), MU(26), MU(27), MU(28), MU(29),
};

void paper_hw_init(paper_hw_state *s)
{
    int i;
    for (i = 0; i < N; ++i) {
        s->z[i][0] = R(0.0);
        s->z[i][1] = R(0.0);
        s->theta[i] = R(0.0);
    }
    for (i = 0; i <= N; ++i) {
        s->phi[i] = R(0.0);
    }
}

/* Psi_i = sum_j exp(-2 |xbar_i - mu_j|^2 / w^2), xbar_i = (x_1..x_i)   (Lemma 1) */
static hw_real psi(const hw_real x[N], int i)
{
    hw_real sum = R(0.0);
    int j, l;
    for (j = 0; j < NODES; ++j) {
        hw_real d2 = R(0.0);
        for (l = 0; l <= i; ++l) {
            const hw_real d = x[l] - MU_TABLE[j];
            d2 += d * d;
        }
        sum += EXP(R(-2.0) * d2 / (WIDTH * WIDTH));
    }
    return sum;
}

int paper_hw_step(paper_hw_state *s, const hw_real x[N], hw_real y_r, hw_real *u)
{
    hw_real v[N], dphi[N + 1], S[N], Psi[N], alpha[N];
    int i;

    /* the signals, i = 1..n in order (v_i = y_r, then alpha_{i-1}) */
    for (i = 0; i < N; ++i) {
        const hw_real phi_before = (i == 0) ? R(0.0) : s->phi[i - 1];
        v[i] = (i == 0) ? y_r : alpha[i - 1];
        dphi[i] = A * s->phi[i + 1] + B * (s->z[i][0] - v[i]) - A * phi_before - C * s->phi[i];   /* eq. 23 */
        S[i] = x[i] - s->z[i][0] - s->phi[i];
        Psi[i] = psi(x, i);
        alpha[i] = -K[i] * S[i] - S[i] * s->theta[i] * Psi[i] / (R(2.0) * EPS * EPS) - S[i] / R(2.0)
                   + BETA * s->z[i][1] + dphi[i];                  /* eq. 14, 19 with g_i = 1 */
    }
    dphi[N] = -C * s->phi[N] - A * s->phi[N - 1];                  /* eq. 23, the last one */
    *u = alpha[N - 1];

    /* forward Euler over one sample, x and y_r held */
    for (i = 0; i < N; ++i) {
        const hw_real z1 = s->z[i][0], z2 = s->z[i][1];
        s->z[i][0] = z1 + DT * (BETA * z2);                                            /* eq. 3 */
        s->z[i][1] = z2 + DT * (R(-2.0) * GAMMA * BETA * z2 - BETA * (z1 - v[i]));
        s->theta[i] += DT * (H * S[i] * S[i] * Psi[i] / (R(2.0) * EPS * EPS) - SIGMA * s->theta[i]);  /* eq. 16 */
    }
    for (i = 0; i <= N; ++i) {
        s->phi[i] += DT * dphi[i];
    }
    return 0;
}
