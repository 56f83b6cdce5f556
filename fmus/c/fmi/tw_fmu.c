/*
 * tw_fmu.c - the instance logic every telewalk FMU shares (see tw_fmu.h).
 *
 * Rules enforced here, the same for FMI 2.0 and 3.0:
 *   - a value reference must exist and have the type of the call;
 *   - outputs and locals cannot be set; fixed parameters only before the end of
 *     initialization; tunable parameters and inputs at any time before terminate;
 *   - a Float64 value must be finite;
 *   - the model's parameter check runs at the end of initialization and after a
 *     tunable parameter is set in step mode (a refused value is put back);
 *   - a refused call logs a message that names the variable or parameter and returns
 *     an error status; a failed step leaves the instance failed (only reset or free).
 */
#include "tw_fmu.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CATEGORY_ERROR "logStatusError"

static void set_start_values(tw_instance *c) {
    for (size_t vr = 0; vr < TW_N_VARS; ++vr) {
        const tw_var *v = &TW_VARS[vr];
        c->real[vr] = v->type == TW_FLOAT64 ? v->start : 0.0;
        c->integer[vr] = v->type == TW_INT32 ? (int32_t)v->start : 0;
        c->boolean[vr] = v->type == TW_BOOLEAN ? v->start != 0.0 : false;
    }
}

void tw_log(tw_instance *c, tw_status status, const char *category, const char *fmt, ...) {
    if (c == NULL || c->log == NULL) return;
    if (!c->logging_on && status == TW_OK) return;
    char message[TW_MESSAGE_LEN];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    c->log(c->log_env, c->name, status, category, message);
}

tw_status tw_refuse(tw_instance *c, const char *function, const char *fmt, ...) {
    char reason[TW_MESSAGE_LEN];
    va_list args;
    va_start(args, fmt);
    vsnprintf(reason, sizeof reason, fmt, args);
    va_end(args);
    tw_log(c, TW_ERROR, CATEGORY_ERROR, "%s: %s", function, reason);
    return TW_ERROR;
}

tw_instance *tw_instantiate(const char *name, tw_log_fn log, void *log_env, bool logging_on) {
    tw_instance *c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    const char *n = name != NULL ? name : TW_MODEL_IDENTIFIER;
    c->name = malloc(strlen(n) + 1);
    if (c->name == NULL) {
        free(c);
        return NULL;
    }
    strcpy(c->name, n);
    c->log = log;
    c->log_env = log_env;
    c->logging_on = logging_on;
    set_start_values(c);
    c->state = TW_INSTANTIATED;
    if (tw_model_create(c) != 0) {
        tw_log(c, TW_ERROR, CATEGORY_ERROR, "instantiate: out of memory");
        free(c->name);
        free(c);
        return NULL;
    }
    return c;
}

void tw_free(tw_instance *c) {
    if (c == NULL) return;
    tw_model_destroy(c);
    free(c->name);
    free(c);
}

tw_status tw_reset(tw_instance *c) {
    if (c == NULL) return TW_ERROR;
    set_start_values(c);
    c->time = 0.0;
    c->state = TW_INSTANTIATED;
    return TW_OK;
}

tw_status tw_enter_initialization(tw_instance *c, double start_time) {
    if (c == NULL) return TW_ERROR;
    if (c->state != TW_INSTANTIATED)
        return tw_refuse(c, "enterInitializationMode", "only allowed right after instantiation");
    if (!isfinite(start_time))
        return tw_refuse(c, "enterInitializationMode", "start time is not finite");
    c->time = start_time;
    c->state = TW_INITIALIZATION;
    return TW_OK;
}

tw_status tw_exit_initialization(tw_instance *c) {
    if (c == NULL) return TW_ERROR;
    if (c->state != TW_INITIALIZATION)
        return tw_refuse(c, "exitInitializationMode", "not in initialization mode");
    char msg[TW_MESSAGE_LEN] = "";
    if (tw_model_check(c, msg, sizeof msg) != 0 || tw_model_initialize(c, msg, sizeof msg) != 0) {
        c->state = TW_FAILED;
        return tw_refuse(c, "exitInitializationMode", "%s", msg);
    }
    c->state = TW_STEP;
    return TW_OK;
}

tw_status tw_terminate(tw_instance *c) {
    if (c == NULL) return TW_ERROR;
    if (c->state != TW_STEP)
        return tw_refuse(c, "terminate", "only allowed in step mode");
    c->state = TW_TERMINATED;
    return TW_OK;
}

tw_status tw_do_step(tw_instance *c, double t, double h) {
    if (c == NULL) return TW_ERROR;
    if (c->state != TW_STEP) return tw_refuse(c, "doStep", "not in step mode");
    if (!(h > 0.0) || !isfinite(h))
        return tw_refuse(c, "doStep", "communication step size must be > 0, got %g", h);
    if (!isfinite(t)) return tw_refuse(c, "doStep", "current communication point is not finite");
    char msg[TW_MESSAGE_LEN] = "";
    if (tw_model_step(c, t, h, msg, sizeof msg) != 0) {
        c->state = TW_FAILED;
        return tw_refuse(c, "doStep", "%s", msg);
    }
    c->time = t + h;
    return TW_OK;
}

/* Whether variable vr may be set now with a value of type `type`; logs why not. */
static tw_status settable(tw_instance *c, const char *function, uint32_t vr, tw_type type) {
    if (vr >= TW_N_VARS) return tw_refuse(c, function, "unknown value reference %u", vr);
    const tw_var *v = &TW_VARS[vr];
    if (v->type != type) return tw_refuse(c, function, "%s has another type", v->name);
    if (c->state == TW_TERMINATED || c->state == TW_FAILED)
        return tw_refuse(c, function, "the instance is terminated or failed");
    switch (v->causality) {
        case TW_OUTPUT:
        case TW_LOCAL:
        case TW_INDEPENDENT:
            return tw_refuse(c, function, "%s is not an input or a parameter", v->name);
        case TW_PARAMETER:
            if (v->variability == TW_FIXED && c->state == TW_STEP)
                return tw_refuse(c, function, "%s is fixed after initialization", v->name);
            return TW_OK;
        case TW_INPUT:
            return TW_OK;
    }
    return TW_OK;
}

static tw_status gettable(tw_instance *c, const char *function, uint32_t vr, tw_type type) {
    if (vr >= TW_N_VARS) return tw_refuse(c, function, "unknown value reference %u", vr);
    if (TW_VARS[vr].type != type)
        return tw_refuse(c, function, "%s has another type", TW_VARS[vr].name);
    return TW_OK;
}

/* After tunable parameters changed in step mode: check them, put the old values back if not. */
static tw_status recheck(tw_instance *c, const char *function, const uint32_t vr[], size_t n,
                         const double old_real[], const int32_t old_int[], const bool old_bool[]) {
    if (c->state != TW_STEP) return TW_OK;
    bool tunable_changed = false;
    for (size_t i = 0; i < n; ++i)
        tunable_changed |= TW_VARS[vr[i]].causality == TW_PARAMETER;
    if (!tunable_changed) return TW_OK;
    char msg[TW_MESSAGE_LEN] = "";
    if (tw_model_check(c, msg, sizeof msg) == 0) return TW_OK;
    for (size_t i = 0; i < n; ++i) {
        if (old_real) c->real[vr[i]] = old_real[i];
        if (old_int) c->integer[vr[i]] = old_int[i];
        if (old_bool) c->boolean[vr[i]] = old_bool[i];
    }
    return tw_refuse(c, function, "%s (value not changed)", msg);
}

#define TW_MAX_SET 256 /* values one set call may change when a recheck may undo it */

tw_status tw_set_float64(tw_instance *c, const uint32_t vr[], size_t n, const double v[]) {
    if (c == NULL) return TW_ERROR;
    if (n > TW_MAX_SET) return tw_refuse(c, "setReal", "too many values in one call");
    double old[TW_MAX_SET];
    for (size_t i = 0; i < n; ++i) {
        if (settable(c, "setReal", vr[i], TW_FLOAT64) != TW_OK) return TW_ERROR;
        if (!isfinite(v[i]))
            return tw_refuse(c, "setReal", "%s: value is not finite", TW_VARS[vr[i]].name);
    }
    for (size_t i = 0; i < n; ++i) {
        old[i] = c->real[vr[i]];
        c->real[vr[i]] = v[i];
    }
    return recheck(c, "setReal", vr, n, old, NULL, NULL);
}

tw_status tw_get_float64(tw_instance *c, const uint32_t vr[], size_t n, double v[]) {
    if (c == NULL) return TW_ERROR;
    for (size_t i = 0; i < n; ++i) {
        if (gettable(c, "getReal", vr[i], TW_FLOAT64) != TW_OK) return TW_ERROR;
        v[i] = TW_VARS[vr[i]].causality == TW_INDEPENDENT ? c->time : c->real[vr[i]];
    }
    return TW_OK;
}

tw_status tw_set_int32(tw_instance *c, const uint32_t vr[], size_t n, const int32_t v[]) {
    if (c == NULL) return TW_ERROR;
    if (n > TW_MAX_SET) return tw_refuse(c, "setInteger", "too many values in one call");
    int32_t old[TW_MAX_SET];
    for (size_t i = 0; i < n; ++i)
        if (settable(c, "setInteger", vr[i], TW_INT32) != TW_OK) return TW_ERROR;
    for (size_t i = 0; i < n; ++i) {
        old[i] = c->integer[vr[i]];
        c->integer[vr[i]] = v[i];
    }
    return recheck(c, "setInteger", vr, n, NULL, old, NULL);
}

tw_status tw_get_int32(tw_instance *c, const uint32_t vr[], size_t n, int32_t v[]) {
    if (c == NULL) return TW_ERROR;
    for (size_t i = 0; i < n; ++i) {
        if (gettable(c, "getInteger", vr[i], TW_INT32) != TW_OK) return TW_ERROR;
        v[i] = c->integer[vr[i]];
    }
    return TW_OK;
}

tw_status tw_set_boolean(tw_instance *c, const uint32_t vr[], size_t n, const bool v[]) {
    if (c == NULL) return TW_ERROR;
    if (n > TW_MAX_SET) return tw_refuse(c, "setBoolean", "too many values in one call");
    bool old[TW_MAX_SET];
    for (size_t i = 0; i < n; ++i)
        if (settable(c, "setBoolean", vr[i], TW_BOOLEAN) != TW_OK) return TW_ERROR;
    for (size_t i = 0; i < n; ++i) {
        old[i] = c->boolean[vr[i]];
        c->boolean[vr[i]] = v[i];
    }
    return recheck(c, "setBoolean", vr, n, NULL, NULL, old);
}

tw_status tw_get_boolean(tw_instance *c, const uint32_t vr[], size_t n, bool v[]) {
    if (c == NULL) return TW_ERROR;
    for (size_t i = 0; i < n; ++i) {
        if (gettable(c, "getBoolean", vr[i], TW_BOOLEAN) != TW_OK) return TW_ERROR;
        v[i] = c->boolean[vr[i]];
    }
    return TW_OK;
}
