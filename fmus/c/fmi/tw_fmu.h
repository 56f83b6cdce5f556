/*
 * tw_fmu.h - the small model interface behind telewalk's FMI glue.
 *
 * Every telewalk FMU is three pieces of C:
 *   1. the FMI glue (fmi2_cs.c or fmi3_cs.c), generic, written once;
 *   2. the common instance logic (tw_fmu.c): variable table, state machine,
 *      checks on set, logging;
 *   3. one model file (fmus/c/models/<model>.c) implementing the five
 *      functions declared at the end of this header, plus whatever it calls
 *      (CasADi-generated dynamics, the link model).
 * The variable table (names, types, causality, variability, start values)
 * and the value-reference macros VR_<name> are generated into tw_vars.h /
 * tw_vars.c from the Python description of the model (fmus/description.py),
 * the same description that gives modelDescription.xml.
 *
 * Value references are unique across all types (as FMI 3.0 requires; valid
 * for FMI 2.0 too) and index the instance's value arrays directly.
 */
#ifndef TW_FMU_H
#define TW_FMU_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tw_vars.h"

/* Length of the message buffer a model writes its complaints into. */
#define TW_MESSAGE_LEN 512

typedef enum { TW_FLOAT64 = 0, TW_INT32 = 1, TW_BOOLEAN = 2 } tw_type;

typedef enum {
    TW_PARAMETER = 0,
    TW_INPUT = 1,
    TW_OUTPUT = 2,
    TW_LOCAL = 3,
    TW_INDEPENDENT = 4 /* time: read-only, the instance's current time */
} tw_causality;

typedef enum {
    TW_FIXED = 0,
    TW_TUNABLE = 1,
    TW_CONTINUOUS = 2,
    TW_DISCRETE = 3
} tw_variability;

/* One model variable (one row of the generated table TW_VARS). */
typedef struct {
    const char *name;
    tw_type type;
    tw_causality causality;
    tw_variability variability;
    double start; /* start value (Int32 and Boolean values converted) */
} tw_var;

extern const tw_var TW_VARS[TW_N_VARS];

/* Life cycle of an instance (the common subset of FMI 2.0 and 3.0 co-simulation). */
typedef enum {
    TW_INSTANTIATED = 0,
    TW_INITIALIZATION = 1,
    TW_STEP = 2,
    TW_TERMINATED = 3,
    TW_FAILED = 4
} tw_state;

/* Status as the glue reports it (mapped to fmi2Status / fmi3Status). */
typedef enum { TW_OK = 0, TW_WARNING = 1, TW_ERROR = 3 } tw_status;

/* Logger of the importer, wrapped by the glue: (env, instance, status, category, message). */
typedef void (*tw_log_fn)(void *env, const char *instance_name, tw_status status,
                          const char *category, const char *message);

typedef struct tw_instance {
    char *name;
    double real[TW_N_VARS];
    int32_t integer[TW_N_VARS];
    bool boolean[TW_N_VARS];
    tw_state state;
    double time;
    bool logging_on;
    tw_log_fn log;
    void *log_env;
    void *model; /* the model's private state */
} tw_instance;

/* ---- common instance logic (tw_fmu.c) --------------------------------------------- */

tw_instance *tw_instantiate(const char *name, tw_log_fn log, void *log_env, bool logging_on);
void tw_free(tw_instance *c);
tw_status tw_reset(tw_instance *c);
tw_status tw_enter_initialization(tw_instance *c, double start_time);
tw_status tw_exit_initialization(tw_instance *c);
tw_status tw_terminate(tw_instance *c);
tw_status tw_do_step(tw_instance *c, double t, double h);
tw_status tw_set_float64(tw_instance *c, const uint32_t vr[], size_t n, const double v[]);
tw_status tw_get_float64(tw_instance *c, const uint32_t vr[], size_t n, double v[]);
tw_status tw_set_int32(tw_instance *c, const uint32_t vr[], size_t n, const int32_t v[]);
tw_status tw_get_int32(tw_instance *c, const uint32_t vr[], size_t n, int32_t v[]);
tw_status tw_set_boolean(tw_instance *c, const uint32_t vr[], size_t n, const bool v[]);
tw_status tw_get_boolean(tw_instance *c, const uint32_t vr[], size_t n, bool v[]);
/* Log through the importer's logger (printf-style; categories of modelDescription.xml). */
void tw_log(tw_instance *c, tw_status status, const char *category, const char *fmt, ...);
/* Refuse a call: log the reason as an error, return TW_ERROR. */
tw_status tw_refuse(tw_instance *c, const char *function, const char *fmt, ...);

/* ---- implemented by each model (fmus/c/models/<model>.c) -------------------------- */

/* Allocate the private state (c->model); the variables already hold their start values. */
int tw_model_create(tw_instance *c);
/* Free the private state. */
void tw_model_destroy(tw_instance *c);
/* Whether the parameters are acceptable: 0 if so, else nonzero with a message naming
 * the parameter written into msg. Called at the end of initialization and whenever a
 * tunable parameter is set in step mode. */
int tw_model_check(const tw_instance *c, char *msg, size_t msg_len);
/* End of initialization: reset the private state from the parameters and start values,
 * compute the outputs at the start time. 0 on success, else nonzero with a message. */
int tw_model_initialize(tw_instance *c, char *msg, size_t msg_len);
/* Advance from t to t + h with the inputs held (zero-order hold) and write the outputs at
 * t + h. 0 on success, else nonzero with a message. */
int tw_model_step(tw_instance *c, double t, double h, char *msg, size_t msg_len);

#endif /* TW_FMU_H */
