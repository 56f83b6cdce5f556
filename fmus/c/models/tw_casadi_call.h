/*
 * tw_casadi_call.h - calling a CasADi-generated function from a model.
 *
 * A CasADi function f is called as f(arg, res, iw, w, mem) with work arrays
 * whose sizes f_work() reports; tw_casadi_work allocates them once per
 * instance so that a step never allocates.
 *
 * Include the model's generated header (tw_<model>_dynamics.h) first: it
 * defines casadi_real and casadi_int. This header includes no generated code,
 * so each FMU compiles only its own model's dynamics.
 */
#ifndef TW_CASADI_CALL_H
#define TW_CASADI_CALL_H

#include <stdlib.h>

#ifndef casadi_real
#error "include the model's generated tw_<model>_dynamics.h before tw_casadi_call.h"
#endif

typedef int (*tw_casadi_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                            casadi_real *w, int mem);
typedef int (*tw_casadi_work_fn)(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw,
                                 casadi_int *sz_w);

typedef struct {
    const casadi_real **arg;
    casadi_real **res;
    casadi_int *iw;
    casadi_real *w;
} tw_casadi_work;

/* Allocate the work arrays of a function; 0 on success. */
static inline int tw_casadi_work_new(tw_casadi_work *k, tw_casadi_work_fn work) {
    casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0;
    if (work(&n_arg, &n_res, &n_iw, &n_w) != 0) return 1;
    k->arg = calloc((size_t)n_arg + 1, sizeof *k->arg);
    k->res = calloc((size_t)n_res + 1, sizeof *k->res);
    k->iw = calloc((size_t)n_iw + 1, sizeof *k->iw);
    k->w = calloc((size_t)n_w + 1, sizeof *k->w);
    return k->arg == NULL || k->res == NULL || k->iw == NULL || k->w == NULL;
}

static inline void tw_casadi_work_free(tw_casadi_work *k) {
    free((void *)k->arg);
    free(k->res);
    free(k->iw);
    free(k->w);
}

/* State of a six-axis admittance (eq. 4 or eq. 8): the 12 states and the step's work. */
#define TW_ADMITTANCE_STATES 12

typedef struct {
    double x[TW_ADMITTANCE_STATES]; /* (position offset, its rate) per axis */
    tw_casadi_work work;
} tw_admittance_state;

/* Allocate an admittance state for the generated step whose work sizes `work` reports;
 * NULL when out of memory. */
static inline tw_admittance_state *tw_admittance_new(tw_casadi_work_fn work) {
    tw_admittance_state *s = calloc(1, sizeof *s);
    if (s == NULL) return NULL;
    if (tw_casadi_work_new(&s->work, work) != 0) {
        tw_casadi_work_free(&s->work);
        free(s);
        return NULL;
    }
    return s;
}

static inline void tw_admittance_free(tw_admittance_state *s) {
    if (s == NULL) return;
    tw_casadi_work_free(&s->work);
    free(s);
}

#endif /* TW_CASADI_CALL_H */
