/* Every fmi2 function of a native co-simulation FMU, once, over the generated table fmu_this.
 *
 * The state machine follows FMI 2.0 (instantiated -> initialization -> stepping -> terminated;
 * fmi2Reset goes back to instantiated with the start values). Errors never end the host:
 * recoverable ones (a bad value reference, a parameter set after initialization, a parameter
 * that breaks its rule, a step size other than the sample time) return fmi2Error and leave the
 * instance as it was; a step the model cannot complete (a measured profile that ends) returns
 * fmi2Discard and later steps are refused until fmi2Reset. fmi2Fatal is never returned: nothing
 * here leaves an instance unusable. Errors are logged at logStatusError whether or not debug
 * logging is on; warnings only when it is.
 *
 * Memory comes from the host's allocateMemory/freeMemory (libc's calloc/free if the host gives
 * none), at instantiation, initialization and for FMU states; fmi2DoStep allocates nothing and
 * logs nothing on its normal path. There is no global mutable state: everything lives in the
 * instance.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_framework.h"

#ifdef _WIN32
#define FMU_WINDOWS 1
#else
#define FMU_WINDOWS 0
#endif

typedef enum fmu_mode { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEPPING, MODE_TERMINATED } fmu_mode;

#define MESSAGE_SIZE 1024
#define STATE_MAGIC 0x53504653u /* "SPFS" */
#define STATE_VERSION 1u

typedef struct fmu_instance {
    const fmu_description *d;
    fmi2CallbackFunctions callbacks;
    sp_allocator allocator;
    char *name;
    char *resource_dir;       /* NULL when the host gave no usable resource location */
    int logging_on;
    fmu_mode mode;
    int failed;               /* a step failed: later steps are refused until fmi2Reset */
    fmu_value *values;        /* by value reference */
    void *model;              /* NULL until built */
    int outputs_stale;
    double start_time;
    long steps;
    char message_buffer[MESSAGE_SIZE];
    fmu_text message;
    char log_buffer[MESSAGE_SIZE + 256];
    char failure[MESSAGE_SIZE];
} fmu_instance;

typedef struct fmu_state {
    size_t size;
    unsigned char *bytes;
} fmu_state;

/* --- memory and logging ----------------------------------------------------------------------- */

static void *host_allocate(void *context, size_t count, size_t size)
{
    const fmi2CallbackFunctions *callbacks = (const fmi2CallbackFunctions *)context;
    return callbacks->allocateMemory(count, size);
}

static void host_release(void *context, void *pointer)
{
    const fmi2CallbackFunctions *callbacks = (const fmi2CallbackFunctions *)context;
    callbacks->freeMemory(pointer);
}

static char *copy_string(const sp_allocator *allocator, const char *text)
{
    const size_t length = strlen(text);
    char *copy = (char *)sp_allocate_bytes(allocator, length + 1);
    if (copy != NULL) {
        memcpy(copy, text, length + 1);
    }
    return copy;
}

/* The logger gets the line as its format string with every % doubled and no arguments, so that
 * hosts that print the format without formatting it (fmpy) and hosts that format it both show it. */
static void log_text(fmu_instance *inst, fmi2Status status, const char *category, const char *where,
                     const char *text)
{
    char *out = inst->log_buffer, *const end = inst->log_buffer + sizeof inst->log_buffer - 2;
    const char *parts[3];
    size_t i;
    if (inst->callbacks.logger == NULL || (status < fmi2Error && !inst->logging_on)) {
        return;
    }
    parts[0] = where;
    parts[1] = ": ";
    parts[2] = text;
    for (i = 0; i < 3; ++i) {
        const char *p;
        for (p = parts[i]; *p != '\0' && out < end; ++p) {
            if (*p == '%') {
                *out++ = '%';
            }
            *out++ = *p;
        }
    }
    *out = '\0';
    inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, status, category, inst->log_buffer);
}

static fmi2Status fail(fmu_instance *inst, const char *where, const char *text)
{
    log_text(inst, fmi2Error, "logStatusError", where, text);
    return fmi2Error;
}

static fmu_text *start_message(fmu_instance *inst)
{
    inst->message.buffer = inst->message_buffer;
    inst->message.size = sizeof inst->message_buffer;
    fmu_text_clear(&inst->message);
    return &inst->message;
}

static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

static fmi2Status bad_reference(fmu_instance *inst, const char *where, fmi2ValueReference vr, int settable,
                                fmu_type type)
{
    fmu_text *text = start_message(inst);
    fmu_text_append(text, "valueReference ");
    fmu_text_append_integer(text, (long)vr);
    fmu_text_append(text, settable ? " is not a settable " : " is not a ");
    fmu_text_append(text, TYPE_NAMES[type]);
    return fail(inst, where, text->buffer);
}

/* --- values and the model --------------------------------------------------------------------- */

static void free_strings(fmu_instance *inst)
{
    size_t i;
    for (i = 0; i < inst->d->variable_count; ++i) {
        if (inst->d->variables[i].type == FMU_STRING) {
            sp_release(&inst->allocator, inst->values[i].string);
            inst->values[i].string = NULL;
        }
    }
}

static int set_start_values(fmu_instance *inst)
{
    size_t i;
    for (i = 0; i < inst->d->variable_count; ++i) {
        const fmu_variable *v = &inst->d->variables[i];
        switch (v->type) {
        case FMU_REAL:
            inst->values[i].real = v->real_start;
            break;
        case FMU_INTEGER:
            inst->values[i].integer = v->integer_start;
            break;
        case FMU_BOOLEAN:
            inst->values[i].boolean = v->integer_start;
            break;
        case FMU_STRING:
            inst->values[i].string = copy_string(&inst->allocator, v->string_start);
            if (inst->values[i].string == NULL) {
                return -1;
            }
            break;
        }
    }
    return 0;
}

static void destroy_model(fmu_instance *inst)
{
    if (inst->model != NULL) {
        inst->d->model->destroy(&inst->allocator, inst->model);
        inst->model = NULL;
    }
}

/* Validate the parameters and create the model (at initialization); the message on failure names
 * the parameter, its value and the rule, as the Python FMU's does. */
static fmi2Status build_model(fmu_instance *inst, const char *where)
{
    fmu_text *text;
    fmu_text reason;
    char reason_buffer[MESSAGE_SIZE];
    if (inst->model != NULL) {
        return fmi2OK;
    }
    reason.buffer = reason_buffer;
    reason.size = sizeof reason_buffer;
    fmu_text_clear(&reason);
    if (fmu_validate(inst->d->variables, inst->d->variable_count, inst->d->checks, inst->d->check_count,
                     inst->values, inst->d->sample_time_vr, &reason) == 0 &&
        inst->d->model->create(&inst->allocator, inst->values, inst->resource_dir, &inst->model, &reason) ==
            FMU_MODEL_OK) {
        inst->outputs_stale = 1;
        return fmi2OK;
    }
    inst->model = NULL;
    text = start_message(inst);
    fmu_text_append(text, inst->d->kind);
    fmu_text_append(text, " ");
    fmu_text_append(text, inst->name);
    fmu_text_append(text, ": ");
    fmu_text_append(text, reason.buffer);
    return fail(inst, where, text->buffer);
}

static fmi2Status refresh_outputs(fmu_instance *inst, const char *where)
{
    if (inst->model == NULL) {
        const fmi2Status status = build_model(inst, where);
        if (status != fmi2OK) {
            return status;
        }
    }
    if (inst->outputs_stale) {
        inst->d->model->outputs(inst->model, inst->values);
        inst->outputs_stale = 0;
    }
    return fmi2OK;
}

/* --- instance life cycle ----------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

static void free_instance(fmu_instance *inst)
{
    sp_allocator allocator = inst->allocator;
    destroy_model(inst);
    if (inst->values != NULL) {
        free_strings(inst);
        sp_release(&allocator, inst->values);
    }
    sp_release(&allocator, inst->name);
    sp_release(&allocator, inst->resource_dir);
    sp_release(&allocator, inst);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    sp_allocator allocator;
    fmu_instance *inst;
    const char *name = instanceName != NULL ? instanceName : "";
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    if (functions->allocateMemory != NULL && functions->freeMemory != NULL) {
        allocator.allocate = host_allocate;
        allocator.release = host_release;
        allocator.context = NULL;  /* set to the instance's own copy below */
    } else {
        allocator = sp_libc_allocator();
    }
    {
        /* The instance is allocated with the host's functions as given (their copy lives inside it). */
        sp_allocator first = allocator;
        if (first.allocate == host_allocate) {
            first.context = (void *)functions;
        }
        inst = (fmu_instance *)sp_allocate_bytes(&first, sizeof *inst);
    }
    if (inst == NULL) {
        return NULL;
    }
    inst->d = &fmu_this;
    inst->callbacks = *functions;
    inst->allocator = allocator;
    if (allocator.allocate == host_allocate) {
        inst->allocator.context = &inst->callbacks;
    }
    inst->logging_on = loggingOn ? 1 : 0;
    inst->name = copy_string(&inst->allocator, name);
    inst->values = (fmu_value *)sp_allocate_bytes(&inst->allocator, inst->d->variable_count * sizeof(fmu_value));
    if (inst->name == NULL || inst->values == NULL || set_start_values(inst) != 0) {
        free_instance(inst);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        fail(inst, "fmi2Instantiate", "this FMU supports co-simulation only");
        free_instance(inst);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, inst->d->guid) != 0) {
        fmu_text *text = start_message(inst);
        fmu_text_append(text, "GUID ");
        fmu_text_append_string_repr(text, fmuGUID != NULL ? fmuGUID : "");
        fmu_text_append(text, " does not match this FMU's ");
        fmu_text_append(text, inst->d->guid);
        fail(inst, "fmi2Instantiate", text->buffer);
        free_instance(inst);
        return NULL;
    }
    if (fmuResourceLocation != NULL && fmuResourceLocation[0] != '\0') {
        const size_t size = strlen(fmuResourceLocation) + 3;
        inst->resource_dir = (char *)sp_allocate_bytes(&inst->allocator, size);
        if (inst->resource_dir == NULL) {
            free_instance(inst);
            return NULL;
        }
        if (fmu_uri_to_path(fmuResourceLocation, FMU_WINDOWS, inst->resource_dir, size) != 0) {
            fmu_text *text = start_message(inst);
            fmu_text_append(text, "resource location ");
            fmu_text_append_string_repr(text, fmuResourceLocation);
            fmu_text_append(text, " is not a file URI; relative profile paths cannot be resolved");
            log_text(inst, fmi2Warning, "logStatusWarning", "fmi2Instantiate", text->buffer);
            sp_release(&inst->allocator, inst->resource_dir);
            inst->resource_dir = NULL;
        }
    }
    inst->mode = MODE_INSTANTIATED;
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c != NULL) {
        free_instance((fmu_instance *)c);
    }
}

static const char *const CATEGORIES[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                         "logStatusFatal", "logAll"};

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    fmu_instance *inst = (fmu_instance *)c;
    size_t i, j;
    if (inst == NULL) {
        return fmi2Error;
    }
    for (i = 0; i < nCategories; ++i) {
        int known = 0;
        for (j = 0; j < sizeof CATEGORIES / sizeof CATEGORIES[0]; ++j) {
            known |= categories != NULL && categories[i] != NULL && strcmp(categories[i], CATEGORIES[j]) == 0;
        }
        if (!known) {
            fmu_text *text = start_message(inst);
            fmu_text_append(text, "unknown log category ");
            fmu_text_append_string_repr(text, categories != NULL && categories[i] != NULL ? categories[i] : "");
            return fail(inst, "fmi2SetDebugLogging", text->buffer);
        }
    }
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (inst == NULL) {
        return fmi2Error;
    }
    if (inst->mode != MODE_INSTANTIATED) {
        return fail(inst, "fmi2SetupExperiment", "allowed only after fmi2Instantiate or fmi2Reset");
    }
    if (!isfinite(startTime)) {
        return fail(inst, "fmi2SetupExperiment", "startTime must be finite");
    }
    inst->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL) {
        return fmi2Error;
    }
    if (inst->mode != MODE_INSTANTIATED) {
        return fail(inst, "fmi2EnterInitializationMode", "allowed only after fmi2SetupExperiment");
    }
    inst->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    if (inst == NULL) {
        return fmi2Error;
    }
    if (inst->mode != MODE_INITIALIZATION) {
        return fail(inst, "exit_initialization_mode", "allowed only in initialization mode");
    }
    status = build_model(inst, "exit_initialization_mode");
    if (status != fmi2OK) {
        return status;
    }
    inst->mode = MODE_STEPPING;
    inst->steps = 0;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL) {
        return fmi2Error;
    }
    if (inst->mode != MODE_STEPPING) {
        return fail(inst, "fmi2Terminate", "allowed only after fmi2ExitInitializationMode");
    }
    inst->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL) {
        return fmi2Error;
    }
    destroy_model(inst);
    free_strings(inst);
    if (set_start_values(inst) != 0) {
        return fail(inst, "fmi2Reset", "out of memory");
    }
    inst->mode = MODE_INSTANTIATED;
    inst->failed = 0;
    inst->steps = 0;
    inst->start_time = 0.0;
    return fmi2OK;
}

/* --- getting and setting values ---------------------------------------------------------------- */

static int is_calculated(const fmu_variable *v)
{
    return v->causality == FMU_OUTPUT || v->causality == FMU_CALCULATED_PARAMETER;
}

static fmi2Status check_get(fmu_instance *inst, const fmi2ValueReference vr[], size_t nvr, fmu_type type,
                            const char *where)
{
    size_t i;
    int needs_model = 0;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= inst->d->variable_count || inst->d->variables[vr[i]].type != type) {
            return bad_reference(inst, where, vr[i], 0, type);
        }
        needs_model |= is_calculated(&inst->d->variables[vr[i]]);
    }
    if (needs_model && inst->mode != MODE_INSTANTIATED) {
        return refresh_outputs(inst, where);
    }
    return fmi2OK;
}

/* The value of vr as the host sees it: a calculated value before initialization mode is 0. */
static const fmu_value *shown_value(const fmu_instance *inst, fmi2ValueReference vr)
{
    static const fmu_value ZERO = {0.0};
    if (inst->mode == MODE_INSTANTIATED && is_calculated(&inst->d->variables[vr])) {
        return &ZERO;
    }
    return &inst->values[vr];
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_get(inst, vr, nvr, FMU_REAL, "get Real")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = shown_value(inst, vr[i])->real;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_get(inst, vr, nvr, FMU_INTEGER, "get Integer")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = shown_value(inst, vr[i])->integer;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_get(inst, vr, nvr, FMU_BOOLEAN, "get Boolean")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = shown_value(inst, vr[i])->boolean ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_get(inst, vr, nvr, FMU_STRING, "get String")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = inst->values[vr[i]].string;
    }
    return fmi2OK;
}

/* Check a whole set call before changing anything: every reference settable now. */
static fmi2Status check_set(fmu_instance *inst, const fmi2ValueReference vr[], size_t nvr, fmu_type type,
                            const char *where)
{
    size_t i;
    for (i = 0; i < nvr; ++i) {
        const fmu_variable *v;
        if (vr[i] >= inst->d->variable_count || inst->d->variables[vr[i]].type != type ||
            is_calculated(&inst->d->variables[vr[i]])) {
            return bad_reference(inst, where, vr[i], 1, type);
        }
        v = &inst->d->variables[vr[i]];
        if (v->causality == FMU_PARAMETER && inst->mode != MODE_INSTANTIATED && inst->mode != MODE_INITIALIZATION) {
            fmu_text *text = start_message(inst);
            fmu_text_append(text, "parameter ");
            fmu_text_append(text, v->name);
            fmu_text_append(text, " is fixed: it can be set only before exitInitializationMode");
            return fail(inst, where, text->buffer);
        }
    }
    return fmi2OK;
}

/* After a set: a changed parameter means the model is built again; an input, new outputs. */
static void after_set(fmu_instance *inst, const fmi2ValueReference vr[], size_t nvr)
{
    size_t i;
    for (i = 0; i < nvr; ++i) {
        if (inst->d->variables[vr[i]].causality == FMU_PARAMETER) {
            destroy_model(inst);
        }
    }
    inst->outputs_stale = 1;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_set(inst, vr, nvr, FMU_REAL, "set Real")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        inst->values[vr[i]].real = value[i];
    }
    after_set(inst, vr, nvr);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_set(inst, vr, nvr, FMU_INTEGER, "set Integer")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        inst->values[vr[i]].integer = value[i];
    }
    after_set(inst, vr, nvr);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_set(inst, vr, nvr, FMU_BOOLEAN, "set Boolean")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        inst->values[vr[i]].boolean = value[i] ? 1 : 0;
    }
    after_set(inst, vr, nvr);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2Status status;
    size_t i;
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {
        return fmi2Error;
    }
    if ((status = check_set(inst, vr, nvr, FMU_STRING, "set String")) != fmi2OK) {
        return status;
    }
    for (i = 0; i < nvr; ++i) {
        char *copy = copy_string(&inst->allocator, value[i] != NULL ? value[i] : "");
        if (copy == NULL) {
            return fail(inst, "set String", "out of memory");
        }
        sp_release(&inst->allocator, inst->values[vr[i]].string);
        inst->values[vr[i]].string = copy;
    }
    after_set(inst, vr, nvr);
    return fmi2OK;
}

/* --- stepping ---------------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    fmu_instance *inst = (fmu_instance *)c;
    double ts;
    fmu_model_status result;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst == NULL) {
        return fmi2Error;
    }
    ts = inst->values[inst->d->sample_time_vr].real;
    if (inst->mode != MODE_STEPPING || inst->model == NULL) {
        return fail(inst, "do_step", "do_step before exitInitializationMode");
    }
    if (inst->failed) {
        log_text(inst, fmi2Discard, "logStatusError", "do_step refused: the instance failed earlier",
                 inst->failure);
        return fmi2Discard;
    }
    if (!(fabs(communicationStepSize - ts) <= 1e-9 * ts)) {
        fmu_text *text = start_message(inst);
        fmu_text_append(text, "communication step must equal sample_time=");
        fmu_text_append_real(text, ts);
        fmu_text_append(text, " s, got ");
        fmu_text_append_real(text, communicationStepSize);
        fmu_text_append(text, " s (at t=");
        fmu_text_append_real(text, currentCommunicationPoint);
        fmu_text_append(text, " s)");
        return fail(inst, "do_step", text->buffer);
    }
    result = inst->d->model->step(inst->model, inst->values, start_message(inst));
    inst->outputs_stale = 1;
    if (result == FMU_MODEL_OK) {
        inst->steps += 1;
        return fmi2OK;
    }
    if (result == FMU_MODEL_WARNING) {
        inst->steps += 1;
        log_text(inst, fmi2Warning, "logStatusWarning", "do_step", inst->message.buffer);
        return fmi2OK;
    }
    inst->failed = 1;
    memcpy(inst->failure, inst->message.buffer, inst->message.length + 1);
    log_text(inst, fmi2Discard, "logStatusError", "do_step", inst->failure);
    return fmi2Discard;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return c == NULL ? fmi2Error : fail((fmu_instance *)c, "fmi2CancelStep", "steps are never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL || value == NULL) {
        return fmi2Error;
    }
    if (s == fmi2DoStepStatus) {
        *value = inst->failed ? fmi2Discard : fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL || value == NULL) {
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime) {
        *value = inst->start_time + (double)inst->steps * inst->values[inst->d->sample_time_vr].real;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL || value == NULL) {
        return fmi2Error;
    }
    if (s == fmi2Terminated) {
        *value = inst->failed ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return c == NULL ? fmi2Error : fail((fmu_instance *)c, "fmi2SetRealInputDerivatives", "not supported");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return c == NULL ? fmi2Error : fail((fmu_instance *)c, "fmi2GetRealOutputDerivatives", "not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return c == NULL ? fmi2Error : fail((fmu_instance *)c, "fmi2GetDirectionalDerivative", "not supported");
}

/* --- FMU state ----------------------------------------------------------------------------------
 * A state is one flat blob: a header (magic, version, variable count, total size), the mode, the
 * failure flag and text, the step count, every variable's value (strings with their length), and
 * the model's own blob. The same blob is the serialized form. */

typedef struct blob_writer {
    unsigned char *p;  /* NULL: only count */
    size_t size;
} blob_writer;

static void put(blob_writer *w, const void *data, size_t size)
{
    if (w->p != NULL) {
        memcpy(w->p + w->size, data, size);
    }
    w->size += size;
}

static void put_u64(blob_writer *w, uint64_t value)
{
    put(w, &value, sizeof value);
}

/* Writes the state (w->p may be NULL to count); returns the model's blob offset. */
static size_t write_state(const fmu_instance *inst, blob_writer *w)
{
    size_t i, model_offset;
    const uint64_t model_size = inst->model != NULL ? inst->d->model->state_size(inst->model) : 0;
    const uint64_t failure_length = inst->failed ? strlen(inst->failure) : 0;
    put_u64(w, STATE_MAGIC);
    put_u64(w, STATE_VERSION);
    put_u64(w, inst->d->variable_count);
    put_u64(w, 0);  /* total size, patched by the caller */
    put_u64(w, (uint64_t)inst->mode);
    put_u64(w, (uint64_t)inst->failed);
    put_u64(w, failure_length);
    put(w, inst->failure, (size_t)failure_length);
    put_u64(w, (uint64_t)inst->steps);
    put(w, &inst->start_time, sizeof inst->start_time);
    for (i = 0; i < inst->d->variable_count; ++i) {
        const fmu_value *v = &inst->values[i];
        switch (inst->d->variables[i].type) {
        case FMU_REAL:
            put(w, &v->real, sizeof v->real);
            break;
        case FMU_INTEGER:
        case FMU_BOOLEAN:
            put_u64(w, (uint64_t)(int64_t)v->integer);
            break;
        case FMU_STRING: {
            const uint64_t length = strlen(v->string);
            put_u64(w, length);
            put(w, v->string, (size_t)length);
            break;
        }
        }
    }
    put_u64(w, inst->model != NULL);
    put_u64(w, model_size);
    model_offset = w->size;
    w->size += (size_t)model_size;
    return model_offset;
}

static fmi2Status save_state(fmu_instance *inst, fmu_state *state)
{
    blob_writer counter = {NULL, 0}, writer;
    size_t model_offset;
    uint64_t total;
    write_state(inst, &counter);
    if (state->bytes == NULL || state->size != counter.size) {
        sp_release(&inst->allocator, state->bytes);
        state->bytes = (unsigned char *)sp_allocate_bytes(&inst->allocator, counter.size);
        state->size = state->bytes != NULL ? counter.size : 0;
        if (state->bytes == NULL) {
            return fail(inst, "fmi2GetFMUstate", "out of memory");
        }
    }
    writer.p = state->bytes;
    writer.size = 0;
    model_offset = write_state(inst, &writer);
    total = writer.size;
    memcpy(state->bytes + 3 * sizeof(uint64_t), &total, sizeof total);
    if (inst->model != NULL) {
        inst->d->model->save_state(inst->model, state->bytes + model_offset);
    }
    return fmi2OK;
}

typedef struct blob_reader {
    const unsigned char *p;
    size_t size, at;
    int bad;
} blob_reader;

static void take(blob_reader *r, void *data, size_t size)
{
    if (r->bad || size > r->size - r->at) {
        r->bad = 1;
        memset(data, 0, size);
        return;
    }
    memcpy(data, r->p + r->at, size);
    r->at += size;
}

static uint64_t take_u64(blob_reader *r)
{
    uint64_t value;
    take(r, &value, sizeof value);
    return value;
}

/* Check a blob's header and walk it without changing the instance; 0 if it is a state of this FMU. */
static int check_blob(const fmu_instance *inst, const unsigned char *bytes, size_t size)
{
    blob_reader r;
    size_t i;
    uint64_t model_size;
    r.p = bytes;
    r.size = size;
    r.at = 0;
    r.bad = 0;
    if (take_u64(&r) != STATE_MAGIC || take_u64(&r) != STATE_VERSION ||
        take_u64(&r) != inst->d->variable_count || take_u64(&r) != size || take_u64(&r) > MODE_TERMINATED) {
        return -1;
    }
    take_u64(&r);
    {
        const uint64_t length = take_u64(&r);
        if (length >= MESSAGE_SIZE || length > r.size - r.at) {
            return -1;
        }
        r.at += (size_t)length;
    }
    take_u64(&r);
    r.at += sizeof(double);
    for (i = 0; i < inst->d->variable_count && !r.bad; ++i) {
        if (inst->d->variables[i].type == FMU_REAL) {
            r.at += sizeof(double);
        } else if (inst->d->variables[i].type == FMU_STRING) {
            const uint64_t length = take_u64(&r);
            if (length > r.size - r.at) {
                return -1;
            }
            r.at += (size_t)length;
        } else {
            take_u64(&r);
        }
        if (r.at > r.size) {
            return -1;
        }
    }
    take_u64(&r);
    model_size = take_u64(&r);
    return r.bad || model_size != r.size - r.at ? -1 : 0;
}

static fmi2Status restore_state(fmu_instance *inst, const unsigned char *bytes, size_t size)
{
    blob_reader r;
    size_t i;
    int rebuild = 0, has_model;
    uint64_t length, model_size;
    if (check_blob(inst, bytes, size) != 0) {
        return fail(inst, "fmi2SetFMUstate", "not a state of this FMU (or a corrupted one)");
    }
    r.p = bytes;
    r.size = size;
    r.at = 4 * sizeof(uint64_t);
    r.bad = 0;
    inst->mode = (fmu_mode)take_u64(&r);
    inst->failed = (int)take_u64(&r);
    length = take_u64(&r);
    take(&r, inst->failure, (size_t)length);
    inst->failure[length] = '\0';
    inst->steps = (long)take_u64(&r);
    take(&r, &inst->start_time, sizeof inst->start_time);
    for (i = 0; i < inst->d->variable_count; ++i) {
        fmu_value *v = &inst->values[i];
        const int parameter = inst->d->variables[i].causality == FMU_PARAMETER;
        switch (inst->d->variables[i].type) {
        case FMU_REAL: {
            double x;
            take(&r, &x, sizeof x);
            rebuild |= parameter && memcmp(&x, &v->real, sizeof x) != 0;
            v->real = x;
            break;
        }
        case FMU_INTEGER:
        case FMU_BOOLEAN: {
            const int x = (int)(int64_t)take_u64(&r);
            rebuild |= parameter && x != v->integer;
            v->integer = x;
            break;
        }
        case FMU_STRING: {
            char *copy;
            length = take_u64(&r);
            copy = (char *)sp_allocate_bytes(&inst->allocator, (size_t)length + 1);
            if (copy == NULL) {
                return fail(inst, "fmi2SetFMUstate", "out of memory");
            }
            take(&r, copy, (size_t)length);
            copy[length] = '\0';
            rebuild |= parameter && strcmp(copy, v->string) != 0;
            sp_release(&inst->allocator, v->string);
            v->string = copy;
            break;
        }
        }
    }
    has_model = (int)take_u64(&r);
    model_size = take_u64(&r);
    if (rebuild || !has_model) {
        destroy_model(inst);
    }
    inst->outputs_stale = 1;
    if (!has_model) {
        return fmi2OK;
    }
    if (build_model(inst, "fmi2SetFMUstate") != fmi2OK) {
        return fmi2Error;
    }
    if (inst->d->model->state_size(inst->model) != model_size) {
        destroy_model(inst);
        return fail(inst, "fmi2SetFMUstate", "the model's state has another size than this FMU's");
    }
    inst->d->model->restore_state(inst->model, bytes + r.at);
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    fmu_instance *inst = (fmu_instance *)c;
    fmu_state *state;
    if (inst == NULL || FMUstate == NULL) {
        return fmi2Error;
    }
    state = (fmu_state *)*FMUstate;
    if (state == NULL) {
        state = (fmu_state *)sp_allocate_bytes(&inst->allocator, sizeof *state);
        if (state == NULL) {
            return fail(inst, "fmi2GetFMUstate", "out of memory");
        }
    }
    if (save_state(inst, state) != fmi2OK) {
        if (*FMUstate == NULL) {
            sp_release(&inst->allocator, state);
        }
        return fmi2Error;
    }
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    fmu_instance *inst = (fmu_instance *)c;
    const fmu_state *state = (const fmu_state *)FMUstate;
    if (inst == NULL) {
        return fmi2Error;
    }
    if (state == NULL) {
        return fail(inst, "fmi2SetFMUstate", "no state given");
    }
    return restore_state(inst, state->bytes, state->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (inst == NULL || FMUstate == NULL) {
        return fmi2Error;
    }
    if (*FMUstate != NULL) {
        fmu_state *state = (fmu_state *)*FMUstate;
        sp_release(&inst->allocator, state->bytes);
        sp_release(&inst->allocator, state);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    const fmu_state *state = (const fmu_state *)FMUstate;
    if (c == NULL || state == NULL || size == NULL) {
        return fmi2Error;
    }
    *size = state->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    fmu_instance *inst = (fmu_instance *)c;
    const fmu_state *state = (const fmu_state *)FMUstate;
    if (inst == NULL || state == NULL || serializedState == NULL) {
        return fmi2Error;
    }
    if (size < state->size) {
        return fail(inst, "fmi2SerializeFMUstate", "the buffer is smaller than fmi2SerializedFMUstateSize");
    }
    memcpy(serializedState, state->bytes, state->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    fmu_instance *inst = (fmu_instance *)c;
    fmu_state *state;
    if (inst == NULL || FMUstate == NULL || (size > 0 && serializedState == NULL)) {
        return fmi2Error;
    }
    if (check_blob(inst, (const unsigned char *)serializedState, size) != 0) {
        return fail(inst, "fmi2DeSerializeFMUstate", "not a serialized state of this FMU (or a corrupted one)");
    }
    state = (fmu_state *)sp_allocate_bytes(&inst->allocator, sizeof *state);
    if (state == NULL) {
        return fail(inst, "fmi2DeSerializeFMUstate", "out of memory");
    }
    state->bytes = (unsigned char *)sp_allocate_bytes(&inst->allocator, size);
    if (state->bytes == NULL) {
        sp_release(&inst->allocator, state);
        return fail(inst, "fmi2DeSerializeFMUstate", "out of memory");
    }
    memcpy(state->bytes, serializedState, size);
    state->size = size;
    if (*FMUstate != NULL) {
        fmi2FreeFMUstate(c, FMUstate);
    }
    *FMUstate = state;
    return fmi2OK;
}
