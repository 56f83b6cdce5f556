/*
 * fmi2_cs.c - FMI 2.0 Co-Simulation interface of a telewalk FMU.
 *
 * A thin layer over tw_fmu.c: it maps FMI 2.0 calls and types onto the
 * instance logic and the importer's logger onto tw_log. The FMU declares
 * canHandleVariableCommunicationStepSize, no FMU state, no directional
 * derivatives, no input interpolation; the corresponding calls return
 * fmi2Error with a logged message, as the standard prescribes for an
 * unsupported capability.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "tw_fmu.h"

typedef struct {
    fmi2CallbackFunctions callbacks;
} fmi2_env;

static void fmi2_log(void *env, const char *name, tw_status status, const char *category,
                     const char *message) {
    const fmi2_env *e = env;
    if (e != NULL && e->callbacks.logger != NULL)
        e->callbacks.logger(e->callbacks.componentEnvironment, name, (fmi2Status)status,
                            category, "%s", message);
}

static fmi2Status st(tw_status s) { return (fmi2Status)s; }

static fmi2Status unsupported(fmi2Component c, const char *function) {
    return st(tw_refuse((tw_instance *)c, function, "not supported by this FMU"));
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    ((tw_instance *)c)->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    fmi2_env *env = calloc(1, sizeof *env);
    if (env == NULL) return NULL;
    if (functions != NULL) env->callbacks = *functions;
    const char *name = instanceName != NULL ? instanceName : TW_MODEL_IDENTIFIER;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL ||
        strcmp(fmuGUID, TW_INSTANTIATION_TOKEN) != 0) {
        fmi2_log(env, name, TW_ERROR, "logStatusError",
                 fmuType != fmi2CoSimulation
                     ? "fmi2Instantiate: this FMU supports co-simulation only"
                     : "fmi2Instantiate: the GUID does not match modelDescription.xml");
        free(env);
        return NULL;
    }
    tw_instance *c = tw_instantiate(name, fmi2_log, env, loggingOn != fmi2False);
    if (c == NULL) free(env);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    void *env = ((tw_instance *)c)->log_env;
    tw_free((tw_instance *)c);
    free(env);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (c == NULL) return fmi2Error;
    tw_instance *i = c;
    if (i->state != TW_INSTANTIATED)
        return st(tw_refuse(i, "fmi2SetupExperiment", "only allowed right after instantiation"));
    i->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    return st(tw_enter_initialization(c, ((tw_instance *)c)->time));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return st(tw_exit_initialization(c)); }

fmi2Status fmi2Terminate(fmi2Component c) { return st(tw_terminate(c)); }

fmi2Status fmi2Reset(fmi2Component c) { return st(tw_reset(c)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return st(tw_get_float64(c, vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return st(tw_get_int32(c, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    if (c == NULL) return fmi2Error;
    for (size_t k = 0; k < nvr; ++k) {
        bool b = false;
        if (tw_get_boolean(c, &vr[k], 1, &b) != TW_OK) return fmi2Error;
        value[k] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    return st(tw_refuse(c, "fmi2GetString", "this FMU has no String variables"));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return st(tw_set_float64(c, vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return st(tw_set_int32(c, vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    if (c == NULL) return fmi2Error;
    bool values[TW_N_VARS];
    if (nvr > TW_N_VARS)
        return st(tw_refuse(c, "fmi2SetBoolean", "more values than variables"));
    for (size_t k = 0; k < nvr; ++k) values[k] = value[k] != fmi2False;
    return st(tw_set_boolean(c, vr, nvr, values));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    return st(tw_refuse(c, "fmi2SetString", "this FMU has no String variables"));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)FMUstate;
    return unsupported(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte state[],
                                 size_t size) {
    (void)FMUstate;
    (void)state;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return st(tw_do_step(c, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (c == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus");
    *value = ((tw_instance *)c)->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL) return fmi2Error;
    if (s != fmi2Terminated) return unsupported(c, "fmi2GetBooleanStatus");
    *value = ((tw_instance *)c)->state == TW_FAILED ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
