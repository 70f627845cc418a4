/* The conductance Phi(s2) of meshlevel.flows' scalar nonlinear flows, s2 = |grad u|^2, for the
 * compiled right-hand sides (_gradient.c flow_rhs, implicit/_stencil.c flat_flow_rhs): the formulas
 * of Flow.coefficients, in one place.
 *     kind 1 tv            1 / sqrt(param + s2),  param = eps^2
 *     kind 2 Perona-Malik  exp(-s2 param),        param = 1 / K^2
 *     kind 3 its rational  1 / (1 + s2 param)
 *     kind 4 Beltrami      1 / sqrt(g), g = 1 + param s2 (stored in *g), param = beta^2
 */
#ifndef MESHLEVEL_CONDUCTANCE_H
#define MESHLEVEL_CONDUCTANCE_H
#include <math.h>

static inline double conductance(int kind, double param, double s2, double *g)
{
    switch (kind) {
    case 1: return 1.0 / sqrt(param + s2);
    case 2: return exp(-(s2 * param));
    case 3: return 1.0 / (1.0 + s2 * param);
    default: {
        double gg = 1.0 + param * s2;
        *g = gg;
        return 1.0 / sqrt(gg);
    }
    }
}
#endif
