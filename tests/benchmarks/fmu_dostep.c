/*
 * fmu_dostep.c - the cost of one fmi2DoStep of an FMU, in C alone.
 *
 *   fmu_dostep LIBRARY.so GUID STEP_S N_STEPS VR[=BASE][,VR[=BASE]...] [BOOL_VR]
 *
 * Loads the FMU's shared library and instantiates it (co-simulation); if
 * BOOL_VR is given, sets that Boolean parameter to true before initialization
 * (e.g. SlaveAdmittance's inertia_from_input). Then times N_STEPS calls of
 * fmi2SetReal (all the listed real inputs at once, input i set to
 * BASE_i + (k % 100) * 0.01 at step k, BASE_i = 0 if omitted) + fmi2DoStep;
 * prints the mean cost of one call pair in microseconds. Used by bench_fmus.py.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

/* Most real inputs one run changes every step. */
#define MAX_INPUTS 64
/* Period (in steps) and increment of the input pattern BASE + (k % PERIOD) * INCREMENT. */
#define PERIOD 100
#define INCREMENT 0.01

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)category;
    fprintf(stderr, "%s [%d]: %s\n", name, (int)status, message);
}

#define LOAD(type, name)                                                                   \
    type *name = (type *)dlsym(lib, #name);                                                \
    if (name == NULL) {                                                                    \
        fprintf(stderr, "missing %s\n", #name);                                            \
        return 1;                                                                          \
    }

/* Parse "VR[=BASE],VR[=BASE],..." into vrs/bases; the number of inputs, or -1. */
static int parse_inputs(char *list, fmi2ValueReference *vrs, double *bases) {
    int n = 0;
    for (char *tok = strtok(list, ","); tok != NULL; tok = strtok(NULL, ",")) {
        if (n == MAX_INPUTS) return -1;
        char *eq = strchr(tok, '=');
        bases[n] = eq != NULL ? atof(eq + 1) : 0.0;
        if (eq != NULL) *eq = '\0';
        vrs[n++] = (fmi2ValueReference)atol(tok);
    }
    return n;
}

int main(int argc, char **argv) {
    if (argc != 6 && argc != 7) {
        fprintf(stderr, "usage: %s LIBRARY GUID STEP_S N_STEPS VR[=BASE][,...] [BOOL_VR]\n",
                argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2SetBooleanTYPE, fmi2SetBoolean)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    const double h = atof(argv[3]);
    const long n = atol(argv[4]);
    fmi2ValueReference vrs[MAX_INPUTS];
    double bases[MAX_INPUTS], values[MAX_INPUTS];
    const int n_inputs = parse_inputs(argv[5], vrs, bases);
    if (n_inputs <= 0) {
        fprintf(stderr, "bad input list %s\n", argv[5]);
        return 2;
    }
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c =
        fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "instantiation failed\n");
        return 1;
    }
    if (argc == 7) {
        const fmi2ValueReference bool_vr = (fmi2ValueReference)atol(argv[6]);
        const fmi2Boolean on = fmi2True;
        if (fmi2SetBoolean(c, &bool_vr, 1, &on) != fmi2OK) {
            fprintf(stderr, "setting Boolean %u failed\n", (unsigned)bool_vr);
            return 1;
        }
    }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < n; ++k) {
        const double u = (k % PERIOD) * INCREMENT;
        for (int i = 0; i < n_inputs; ++i) values[i] = bases[i] + u;
        if (fmi2SetReal(c, vrs, (size_t)n_inputs, values) != fmi2OK ||
            fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) {
            fprintf(stderr, "step %ld failed\n", k);
            return 1;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    const double us = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / 1e3 / n;
    printf("%.4f\n", us);
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
