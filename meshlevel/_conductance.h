/* The conductance Phi(s2) of meshlevel.flows' scalar nonlinear flows, s2 = |grad u|^2, for the
 * compiled right-hand sides (_gradient.c flow_rhs, implicit/_stencil.c flat_flow_rhs): the formulas
 * of Flow.coefficients, in one place.
 *     kind 1 tv            1 / sqrt(param + s2),  param = eps^2
 *     kind 2 Perona-Malik  exp(-s2 param),        param = 1 / K^2
 *     kind 3 its rational  1 / (1 + s2 param)
 *     kind 4 Beltrami      1 / sqrt(g), g = 1 + param s2 (stored in *g), param = beta^2
 * The kinds are numbered here only: _gradient exports them as module constants (CONDUCTANCE_TV, ...)
 * and meshlevel.discretization.CONDUCTANCE_KINDS reads them from there for Flow.kernel_code.
 */
#ifndef MESHLEVEL_CONDUCTANCE_H
#define MESHLEVEL_CONDUCTANCE_H
#include <math.h>

#define MESHLEVEL_CONDUCTANCE_TV 1
#define MESHLEVEL_CONDUCTANCE_PM_EXP 2
#define MESHLEVEL_CONDUCTANCE_PM_RATIONAL 3
#define MESHLEVEL_CONDUCTANCE_BELTRAMI 4

static inline double conductance(int kind, double param, double s2, double *g)
{
    switch (kind) {
    case MESHLEVEL_CONDUCTANCE_TV: return 1.0 / sqrt(param + s2);
    case MESHLEVEL_CONDUCTANCE_PM_EXP: return exp(-(s2 * param));
    case MESHLEVEL_CONDUCTANCE_PM_RATIONAL: return 1.0 / (1.0 + s2 * param);
    default: { /* MESHLEVEL_CONDUCTANCE_BELTRAMI */
        double gg = 1.0 + param * s2;
        *g = gg;
        return 1.0 / sqrt(gg);
    }
    }
}
#endif
