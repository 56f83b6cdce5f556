/*
 * fmu_dostep.c - the cost of one fmi2DoStep of an FMU, in C alone.
 *
 *   fmu_dostep LIBRARY.so GUID STEP_S N_STEPS INPUT_VR
 *
 * Loads the FMU's shared library, instantiates it (co-simulation), and times
 * N_STEPS calls of fmi2SetReal (one input) + fmi2DoStep; prints the mean cost
 * of one call pair in microseconds. Used by bench_fmus.py.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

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

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: %s LIBRARY GUID STEP_S N_STEPS INPUT_VR\n", argv[0]);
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
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    const double h = atof(argv[3]);
    const long n = atol(argv[4]);
    const fmi2ValueReference vr = (fmi2ValueReference)atol(argv[5]);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c =
        fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (c == NULL || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < n; ++k) {
        const double u = (k % 100) * 0.01;
        if (fmi2SetReal(c, &vr, 1, &u) != fmi2OK || fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) {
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
