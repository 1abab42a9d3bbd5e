/* paper_step.h: the hand-written yardstick of the paper example (see paper_step.c). */
#ifndef PAPER_HW_STEP_H
#define PAPER_HW_STEP_H

#ifdef PAPER_HW_FLOAT
typedef float hw_real;
#else
typedef double hw_real;
#endif

typedef struct {
    hw_real z[2][2];    /* command filters, eq. 3 */
    hw_real phi[3];     /* compensation signals, eq. 23 */
    hw_real theta[2];   /* adaptive estimates, eq. 16 */
} paper_hw_state;

void paper_hw_init(paper_hw_state *s);
int paper_hw_step(paper_hw_state *s, const hw_real x[2], hw_real y_r, hw_real *u);

#endif
