/* Every fmi2 function of a native co-simulation FMU, once, over the generated table fmu_this.
 *
 * The state machine follows FMI 2.0 (instantiated -> initialization -> stepping -> terminated;
 * fmi2Reset goes back to instantiated with the start values). Errors never end the host:
 * recoverable ones (a bad value reference, a parameter set after initialization, a parameter
 * that breaks its rule, a step size other than the sample time or a currentCommunicationPoint
 * other than the FMU's time) return fmi2Error and leave the instance as it was; a step the model cannot complete (a measured profile that ends) returns
 * fmi2Discard and later steps are refused until fmi2Reset. fmi2Fatal is never returned: nothing
 * here leaves an instance unusable. Errors are logged at logStatusError whether or not debug
 * logging is on; warnings only when it is.
 *
 * Memory comes from the host's allocateMemory/freeMemory (libc's calloc/free if the host gives
 * none), at instantiation, initialization and for FMU states; fmi2DoStep allocates nothing and
 * logs nothing on its normal path. There is no global mutable state: everything lives in the
 * instance.
 *
 * Time (the rules of the pythonfmu family; the description's step_tolerance and remainder_fraction
 * are scenario.STEP_TOLERANCE and REMAINDER_FRACTION): the FMU's time is t_k = startTime + k Ts
 * after k samples, never a sum. The host's currentCommunicationPoint must be within step_tolerance
 * of max(|t_k|, Ts) of t_k; a step within step_tolerance of Ts (relative) is one sample. A step
 * 0 < h < remainder_fraction Ts is the remainder a host that adds Ts up leaves before its stop time,
 * whether or not it declared one: fmi2OK with no new sample (outputs and t_k unchanged), logged once
 * per instance as a warning (seen with debug logging on). A later step must still start within the
 * tolerance of t_k, so in practice it ends the run. Any other step is refused with fmi2Error.
 */
#include <limits.h>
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
    int remainder_logged;     /* a remainder step was logged (once per instance) */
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

/* The Enumeration twins (FMU_CHECK_ENUMERATION checks) applied to values, as parameters.resolved in
 * Python: a twin must be one of its items; one set to an item other than its start writes its option
 * into its string (a copy), unless the string is set to another option too. 0, or 1 with the message
 * written. */
static int apply_enumerations(fmu_instance *inst, fmu_value *values, fmu_text *message)
{
    size_t i;
    for (i = 0; i < inst->d->check_count; ++i) {
        const fmu_check *check = &inst->d->checks[i];
        const fmu_variable *twin = &inst->d->variables[check->vr];
        const fmu_variable *choice = &inst->d->variables[check->other_vr];
        const int item = values[check->vr].integer;
        const char *option, *start, *given;
        char *copy;
        if (check->kind != FMU_CHECK_ENUMERATION) {
            continue;
        }
        if (item < 1 || (size_t)item > choice->rule->option_count) {
            fmu_text_clear(message);
            fmu_text_append(message, twin->name);
            fmu_text_append(message, " must be ");
            fmu_text_append(message, twin->rule->text);
            fmu_text_append(message, ", got ");
            fmu_text_append_integer(message, item);
            return 1;
        }
        if (item == twin->integer_start) {
            continue;
        }
        option = choice->rule->options[item - 1];
        start = choice->rule->options[twin->integer_start - 1];
        given = fmu_option_of(choice->rule, values[check->other_vr].string);
        if (given == NULL) {
            continue; /* not an option: the string's own rule names it */
        }
        if (given != option && given != start) {
            fmu_text_clear(message);
            fmu_text_append(message, twin->name);
            fmu_text_append(message, " = ");
            fmu_text_append_integer(message, item);
            fmu_text_append(message, " (");
            fmu_text_append(message, option);
            fmu_text_append(message, ") and ");
            fmu_text_append(message, choice->name);
            fmu_text_append(message, " = ");
            fmu_text_append_string_repr(message, values[check->other_vr].string);
            fmu_text_append(message, " ");
            fmu_text_append(message, check->message);
            return 1;
        }
        copy = copy_string(&inst->allocator, option);
        if (copy == NULL) {
            fmu_text_clear(message);
            fmu_text_append(message, "out of memory for the string of ");
            fmu_text_append(message, choice->name);
            return 1;
        }
        sp_release(&inst->allocator, values[check->other_vr].string);
        values[check->other_vr].string = copy;
    }
    return 0;
}

/* Validate the parameters in values and create a model from them into *model (NULL on failure);
 * the message on failure names the parameter, its value and the rule, as the Python FMU's does. */
static fmi2Status create_model(fmu_instance *inst, fmu_value *values, void **model, const char *where)
{
    fmu_text *text;
    fmu_text reason;
    char reason_buffer[MESSAGE_SIZE];
    reason.buffer = reason_buffer;
    reason.size = sizeof reason_buffer;
    fmu_text_clear(&reason);
    *model = NULL;
    if (apply_enumerations(inst, values, &reason) == 0 &&
        fmu_validate(inst->d->variables, inst->d->variable_count, inst->d->checks, inst->d->check_count,
                     values, inst->d->sample_time_vr, &reason) == 0 &&
        inst->d->model->create(&inst->allocator, values, inst->resource_dir, model, &reason) == FMU_MODEL_OK) {
        return fmi2OK;
    }
    *model = NULL;
    text = start_message(inst);
    fmu_text_append(text, inst->d->kind);
    fmu_text_append(text, " ");
    fmu_text_append(text, inst->name);
    fmu_text_append(text, ": ");
    fmu_text_append(text, reason.buffer);
    return fail(inst, where, text->buffer);
}

/* The model of the instance's own values (at initialization). */
static fmi2Status build_model(fmu_instance *inst, const char *where)
{
    fmi2Status status;
    if (inst->model != NULL) {
        return fmi2OK;
    }
    status = create_model(inst, inst->values, &inst->model, where);
    if (status == fmi2OK) {
        inst->outputs_stale = 1;
    }
    return status;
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
    inst->remainder_logged = 0;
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

/* The start of every accessor (c, vr, nvr, value): the instance and the arrays there, then the whole call
 * checked by check (check_get, check_set) as where; declares inst, status and i. */
#define FMU_ACCESS_CHECKED(check, TYPE, where)                                                              \
    fmu_instance *inst = (fmu_instance *)c;                                                                 \
    fmi2Status status;                                                                                      \
    size_t i;                                                                                               \
    if (inst == NULL || (nvr > 0 && (vr == NULL || value == NULL))) {                                       \
        return fmi2Error;                                                                                   \
    }                                                                                                       \
    if ((status = check(inst, vr, nvr, TYPE, where)) != fmi2OK) {                                           \
        return status;                                                                                      \
    }

/* fmi2Get<Kind>: the whole call checked, then value[i] = read for each reference (one body for all four). */
#define FMU_GETTER(Kind, TYPE, read)                                                                        \
    fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2##Kind value[]) \
    {                                                                                                       \
        FMU_ACCESS_CHECKED(check_get, TYPE, "get " #Kind)                                                   \
        for (i = 0; i < nvr; ++i) {                                                                         \
            value[i] = read;                                                                                \
        }                                                                                                   \
        return fmi2OK;                                                                                      \
    }

FMU_GETTER(Real, FMU_REAL, shown_value(inst, vr[i])->real)
FMU_GETTER(Integer, FMU_INTEGER, shown_value(inst, vr[i])->integer)
FMU_GETTER(Boolean, FMU_BOOLEAN, shown_value(inst, vr[i])->boolean ? fmi2True : fmi2False)
FMU_GETTER(String, FMU_STRING, inst->values[vr[i]].string)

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

/* fmi2Set<Kind> of the numbers: the whole call checked, each value stored, then after_set. */
#define FMU_SETTER(Kind, TYPE, field, stored)                                                               \
    fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,                    \
                             const fmi2##Kind value[])                                                      \
    {                                                                                                       \
        FMU_ACCESS_CHECKED(check_set, TYPE, "set " #Kind)                                                   \
        for (i = 0; i < nvr; ++i) {                                                                         \
            inst->values[vr[i]].field = stored;                                                             \
        }                                                                                                   \
        after_set(inst, vr, nvr);                                                                           \
        return fmi2OK;                                                                                      \
    }

FMU_SETTER(Real, FMU_REAL, real, value[i])
FMU_SETTER(Integer, FMU_INTEGER, integer, value[i])
FMU_SETTER(Boolean, FMU_BOOLEAN, boolean, value[i] ? 1 : 0)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FMU_ACCESS_CHECKED(check_set, FMU_STRING, "set String")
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
    double ts, now;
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
    now = inst->start_time + (double)inst->steps * ts;
    if (!(fabs(currentCommunicationPoint - now) <= inst->d->step_tolerance * fmax(fabs(now), ts))) {
        fmu_text *text = start_message(inst);
        fmu_text_append(text, "currentCommunicationPoint must be this FMU's time startTime + k*sample_time = ");
        fmu_text_append_real(text, now);
        fmu_text_append(text, " s (k=");
        fmu_text_append_integer(text, inst->steps);
        fmu_text_append(text, ", within ");
        fmu_text_append_real(text, inst->d->step_tolerance);
        fmu_text_append(text, " of max(|t|, sample_time)), got ");
        fmu_text_append_real(text, currentCommunicationPoint);
        fmu_text_append(text, " s");
        return fail(inst, "do_step", text->buffer);
    }
    if (communicationStepSize > 0.0 && communicationStepSize < inst->d->remainder_fraction * ts) {
        if (!inst->remainder_logged) {
            fmu_text *text = start_message(inst);
            inst->remainder_logged = 1;
            fmu_text_append(text, "a remainder step of ");
            fmu_text_append_real(text, communicationStepSize);
            fmu_text_append(text, " s (shorter than ");
            fmu_text_append_real(text, inst->d->remainder_fraction);
            fmu_text_append(text, " of sample_time=");
            fmu_text_append_real(text, ts);
            fmu_text_append(text, " s, at t=");
            fmu_text_append_real(text, currentCommunicationPoint);
            fmu_text_append(text, " s) is taken as the end of the run: no new sample, outputs unchanged "
                                  "(not logged again)");
            log_text(inst, fmi2Warning, "logStatusWarning", "do_step", text->buffer);
        }
        return fmi2OK;
    }
    if (!(fabs(communicationStepSize - ts) <= inst->d->step_tolerance * ts)) {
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
    if (inst->steps >= inst->d->max_steps) {  /* the step count never overflows */
        fmu_text *text = start_message(inst);
        fmu_text_append(text, "the run has reached the limit of ");
        fmu_text_append_integer(text, inst->d->max_steps);
        fmu_text_append(text, " steps (at t=");
        fmu_text_append_real(text, currentCommunicationPoint);
        fmu_text_append(text, " s); reset the instance");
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
 * A state is one flat blob, which is also its serialized form (format 2). Every field is 8 bytes
 * in the platform's byte order (little-endian on linux64 and win64) and every text is padded with
 * zero bytes to a multiple of 8, so each field starts on an 8-byte boundary:
 *
 *   header  magic "SPSTATE\0"; version 2; the blob's length in bytes; its checksum, the CRC-32 of
 *           the bytes after the checksum field; the GUID's length and the GUID (this FMU's);
 *   body    the mode (0 instantiated, 1 initialization, 2 stepping, 3 terminated), the failure flag
 *           and the failure's text (length < 1024), the count of completed steps, the start time,
 *           every variable's value in value-reference order (Real a double, Integer and Boolean a
 *           64-bit integer, String its length and bytes), whether the model exists, the size of
 *           the model's state and that state (the model's flat record, see its model_*.c).
 *
 * A blob is refused with fmi2Error and a logged reason naming the field, unless all of it checks
 * out: magic, version, length equal to the bytes given, checksum, this FMU's GUID, every field
 * within its range (mode 0-3; flags 0 or 1; a failure only when stepping or terminated; steps 0
 * before stepping and within 0..max_steps; a finite start time; Integers within 32 bits; texts
 * without NUL bytes and zero padding; a model exactly when stepping or terminated, possibly in
 * initialization), the model's state of the size and within the ranges of the model built from
 * the blob's parameters (check_state), and nothing after its end. The whole blob is checked before
 * anything changes: a refused blob leaves the instance exactly as it was. */

static const unsigned char STATE_MAGIC[8] = {'S', 'P', 'S', 'T', 'A', 'T', 'E', '\0'};
#define STATE_VERSION 2u
#define STATE_CHECKED_FROM 32u  /* the checksum covers the bytes from here to the end */
#define STATE_MAX_GUID 256u

unsigned long fmu_crc32(const unsigned char *bytes, size_t size)
{
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    int bit;
    for (i = 0; i < size; ++i) {
        crc ^= bytes[i];
        for (bit = 0; bit < 8; ++bit) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return (unsigned long)(crc ^ 0xFFFFFFFFu);
}

static size_t padded(size_t length)
{
    return (length + 7u) & ~(size_t)7u;
}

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

static void put_text(blob_writer *w, const char *text, size_t length)
{
    static const unsigned char ZEROS[8] = {0};
    put_u64(w, length);
    put(w, text, length);
    put(w, ZEROS, padded(length) - length);
}

/* Writes the state (w->p may be NULL to count); returns the model's blob offset. */
static size_t write_state(const fmu_instance *inst, blob_writer *w)
{
    size_t i, model_offset;
    const uint64_t model_size = inst->model != NULL ? inst->d->model->state_size(inst->model) : 0;
    put(w, STATE_MAGIC, sizeof STATE_MAGIC);
    put_u64(w, STATE_VERSION);
    put_u64(w, 0);  /* length, patched by the caller */
    put_u64(w, 0);  /* checksum, patched by the caller */
    put_text(w, inst->d->guid, strlen(inst->d->guid));
    put_u64(w, (uint64_t)inst->mode);
    put_u64(w, (uint64_t)inst->failed);
    put_text(w, inst->failure, inst->failed ? strlen(inst->failure) : 0);
    put_u64(w, (uint64_t)(int64_t)inst->steps);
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
        case FMU_STRING:
            put_text(w, v->string, strlen(v->string));
            break;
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
    uint64_t length, checksum;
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
    if (inst->model != NULL) {
        inst->d->model->save_state(inst->model, state->bytes + model_offset);
    }
    length = writer.size;
    memcpy(state->bytes + 16, &length, sizeof length);
    checksum = fmu_crc32(state->bytes + STATE_CHECKED_FROM, writer.size - STATE_CHECKED_FROM);
    memcpy(state->bytes + 24, &checksum, sizeof checksum);
    return fmi2OK;
}

/* A blob being read: every read is bounds-checked; the first problem is written into message. */
typedef struct blob_reader {
    const unsigned char *p;
    size_t size, at;
    fmu_text *message;
} blob_reader;

static int truncated(blob_reader *r, const char *field)
{
    fmu_text_append(r->message, "the blob ends (at byte ");
    fmu_text_append_integer(r->message, (long)r->size);
    fmu_text_append(r->message, ") inside ");
    fmu_text_append(r->message, field);
    return -1;
}

static int take(blob_reader *r, void *data, size_t size, const char *field)
{
    if (size > r->size - r->at) {
        return truncated(r, field);
    }
    memcpy(data, r->p + r->at, size);
    r->at += size;
    return 0;
}

/* A u64 within minimum..maximum (as signed 64-bit numbers), else the message names it. */
static int take_count(blob_reader *r, const char *field, int64_t minimum, int64_t maximum, int64_t *value)
{
    uint64_t raw;
    if (take(r, &raw, sizeof raw, field) != 0) {
        return -1;
    }
    *value = (int64_t)raw;
    if (*value < minimum || *value > maximum) {
        fmu_text_append(r->message, field);
        fmu_text_append(r->message, " must be within ");
        fmu_text_append_integer(r->message, (long)minimum);
        fmu_text_append(r->message, "..");
        fmu_text_append_integer(r->message, (long)maximum);
        fmu_text_append(r->message, ", got ");
        fmu_text_append_integer(r->message, (long)*value);
        return -1;
    }
    return 0;
}

/* A text of at most maximum bytes, without NUL bytes, zero-padded: *text points into the blob. */
static int take_text(blob_reader *r, const char *field, size_t maximum, const char **text, size_t *length)
{
    int64_t n;
    size_t i;
    if (take_count(r, field, 0, (int64_t)(maximum < (size_t)INT64_MAX ? maximum : (size_t)INT64_MAX), &n) != 0) {
        return -1;
    }
    *length = (size_t)n;
    if (*length > r->size - r->at || padded(*length) > r->size - r->at) {
        return truncated(r, field);
    }
    *text = (const char *)(r->p + r->at);
    for (i = 0; i < padded(*length); ++i) {
        if ((*text)[i] == '\0' && i < *length) {
            fmu_text_append(r->message, field);
            fmu_text_append(r->message, " holds a NUL byte");
            return -1;
        }
        if ((*text)[i] != '\0' && i >= *length) {
            fmu_text_append(r->message, field);
            fmu_text_append(r->message, " is not padded with zero bytes");
            return -1;
        }
    }
    r->at += padded(*length);
    return 0;
}

/* What a checked blob holds besides the variables' values. */
typedef struct parsed_state {
    int64_t mode, failed, steps, has_model;
    const char *failure;
    size_t failure_length;
    double start_time;
    const unsigned char *model_state;
    size_t model_size;
} parsed_state;

static void free_values(fmu_instance *inst, fmu_value *values)
{
    size_t i;
    if (values == NULL) {
        return;
    }
    for (i = 0; i < inst->d->variable_count; ++i) {
        if (inst->d->variables[i].type == FMU_STRING) {
            sp_release(&inst->allocator, values[i].string);
        }
    }
    sp_release(&inst->allocator, values);
}

/* The header: magic, version, length, checksum and GUID. */
static int check_header(const fmu_instance *inst, blob_reader *r)
{
    unsigned char magic[sizeof STATE_MAGIC];
    uint64_t version, length, checksum, actual;
    const char *guid;
    size_t guid_length;
    if (take(r, magic, sizeof magic, "the magic") != 0 || memcmp(magic, STATE_MAGIC, sizeof magic) != 0) {
        fmu_text_clear(r->message);
        fmu_text_append(r->message, "not a state of a native suspension-preview FMU (no \"SPSTATE\" magic)");
        return -1;
    }
    if (take(r, &version, sizeof version, "the version") != 0) {
        return -1;
    }
    if (version != STATE_VERSION) {
        fmu_text_append(r->message, "state format version ");
        fmu_text_append_integer(r->message, (long)version);
        fmu_text_append(r->message, " is not this FMU's (2)");
        return -1;
    }
    if (take(r, &length, sizeof length, "the length") != 0 ||
        take(r, &checksum, sizeof checksum, "the checksum") != 0) {
        return -1;
    }
    if (length != r->size) {
        fmu_text_append(r->message, "the state says it has ");
        fmu_text_append_integer(r->message, (long)length);
        fmu_text_append(r->message, " bytes, got ");
        fmu_text_append_integer(r->message, (long)r->size);
        return -1;
    }
    actual = fmu_crc32(r->p + STATE_CHECKED_FROM, r->size - STATE_CHECKED_FROM);
    if (checksum != actual) {
        fmu_text_append(r->message, "the checksum does not match the bytes: the state is corrupted");
        return -1;
    }
    if (take_text(r, "the GUID", STATE_MAX_GUID, &guid, &guid_length) != 0) {
        return -1;
    }
    if (guid_length != strlen(inst->d->guid) || memcmp(guid, inst->d->guid, guid_length) != 0) {
        fmu_text_append(r->message, "the state is of another FMU: GUID ");
        fmu_text_append(r->message, "'");
        if (guid_length < 64) {
            char copy[64];
            memcpy(copy, guid, guid_length);
            copy[guid_length] = '\0';
            fmu_text_append(r->message, copy);
        }
        fmu_text_append(r->message, "', this FMU's is ");
        fmu_text_append(r->message, inst->d->guid);
        return -1;
    }
    return 0;
}

/* Check the whole framework part of a blob; with values != NULL, also give the variables' values
 * (strings copied) in *values. 0, or -1 with the reason in r->message (nothing allocated). */
static int parse_state(fmu_instance *inst, const unsigned char *bytes, size_t size, parsed_state *s,
                       fmu_value **values, fmu_text *message)
{
    blob_reader r;
    size_t i;
    fmu_value *staged = NULL;
    int64_t model_size;
    r.p = bytes;
    r.size = size;
    r.at = 0;
    r.message = message;
    if (bytes == NULL || size < STATE_CHECKED_FROM) {
        fmu_text_append(message, "the state has ");
        fmu_text_append_integer(message, (long)size);
        fmu_text_append(message, " bytes, fewer than its header");
        return -1;
    }
    if (check_header(inst, &r) != 0 || take_count(&r, "mode", MODE_INSTANTIATED, MODE_TERMINATED, &s->mode) != 0 ||
        take_count(&r, "failed", 0, 1, &s->failed) != 0 ||
        take_text(&r, "the failure's text", MESSAGE_SIZE - 1, &s->failure, &s->failure_length) != 0 ||
        take_count(&r, "steps", 0, s->mode >= MODE_STEPPING ? inst->d->max_steps : 0, &s->steps) != 0 ||
        take(&r, &s->start_time, sizeof s->start_time, "start_time") != 0) {
        return -1;
    }
    if ((s->failed || s->failure_length > 0) && s->mode < MODE_STEPPING) {
        fmu_text_append(message, "a failure is recorded before stepping (mode ");
        fmu_text_append_integer(message, (long)s->mode);
        fmu_text_append(message, ")");
        return -1;
    }
    if (!s->failed && s->failure_length > 0) {
        fmu_text_append(message, "a failure's text without the failure flag");
        return -1;
    }
    if (!isfinite(s->start_time)) {
        fmu_text_append(message, "start_time must be finite, got ");
        fmu_text_append_real(message, s->start_time);
        return -1;
    }
    if (values != NULL) {
        staged = (fmu_value *)sp_allocate_bytes(&inst->allocator, inst->d->variable_count * sizeof(fmu_value));
        if (staged == NULL) {
            fmu_text_append(message, "out of memory");
            return -1;
        }
    }
    for (i = 0; i < inst->d->variable_count; ++i) {
        const fmu_variable *v = &inst->d->variables[i];
        int bad = 0;
        switch (v->type) {
        case FMU_REAL: {
            double x;
            bad = take(&r, &x, sizeof x, v->name);
            if (staged != NULL) {
                staged[i].real = x;
            }
            break;
        }
        case FMU_INTEGER:
        case FMU_BOOLEAN: {
            int64_t x;
            bad = v->type == FMU_INTEGER ? take_count(&r, v->name, INT_MIN, INT_MAX, &x)
                                         : take_count(&r, v->name, 0, 1, &x);
            if (staged != NULL) {
                staged[i].integer = (int)x;
            }
            break;
        }
        case FMU_STRING: {
            const char *text;
            size_t length;
            bad = take_text(&r, v->name, r.size, &text, &length);
            if (!bad && staged != NULL) {
                staged[i].string = (char *)sp_allocate_bytes(&inst->allocator, length + 1);
                if (staged[i].string == NULL) {
                    fmu_text_append(message, "out of memory");
                    bad = 1;
                } else {
                    memcpy(staged[i].string, text, length);
                    staged[i].string[length] = '\0';
                }
            }
            break;
        }
        }
        if (bad) {
            free_values(inst, staged);
            return -1;
        }
    }
    if (take_count(&r, "has_model", 0, 1, &s->has_model) != 0 ||
        take_count(&r, "the model's state size", 0, (int64_t)(r.size - r.at), &model_size) != 0) {
        free_values(inst, staged);
        return -1;
    }
    if ((s->mode == MODE_INSTANTIATED && s->has_model) || (s->mode >= MODE_STEPPING && !s->has_model)) {
        fmu_text_append(message, s->has_model ? "a model before initialization mode" : "no model while stepping");
        free_values(inst, staged);
        return -1;
    }
    s->model_state = r.p + r.at;
    s->model_size = (size_t)model_size;
    if (s->model_size != r.size - r.at) {
        fmu_text_append(message, "the model's state ends before the blob");
        free_values(inst, staged);
        return -1;
    }
    if (values != NULL) {
        *values = staged;
    }
    return 0;
}

static int same_parameters(const fmu_instance *inst, const fmu_value *values)
{
    size_t i;
    for (i = 0; i < inst->d->variable_count; ++i) {
        const fmu_variable *v = &inst->d->variables[i];
        const fmu_value *a = &inst->values[i], *b = &values[i];
        if (v->causality != FMU_PARAMETER) {
            continue;
        }
        if ((v->type == FMU_REAL && memcmp(&a->real, &b->real, sizeof a->real) != 0) ||
            ((v->type == FMU_INTEGER || v->type == FMU_BOOLEAN) && a->integer != b->integer) ||
            (v->type == FMU_STRING && strcmp(a->string, b->string) != 0)) {
            return 0;
        }
    }
    return 1;
}

static fmi2Status refuse_state(fmu_instance *inst, const char *where, const char *reason)
{
    fmu_text *text = start_message(inst);
    fmu_text_append(text, "state refused, the instance is unchanged: ");
    fmu_text_append(text, reason);
    return fail(inst, where, text->buffer);
}

/* Check all of a blob, then (and only then) make it the instance's state. */
static fmi2Status restore_state(fmu_instance *inst, const unsigned char *bytes, size_t size)
{
    static const char *const where = "fmi2SetFMUstate";
    char reason_buffer[MESSAGE_SIZE];
    fmu_text reason;
    parsed_state s;
    fmu_value *values = NULL;
    void *model = NULL;
    int bad;
    reason.buffer = reason_buffer;
    reason.size = sizeof reason_buffer;
    fmu_text_clear(&reason);
    if (parse_state(inst, bytes, size, &s, &values, &reason) != 0) {
        return refuse_state(inst, where, reason.buffer);
    }
    if (s.has_model) {
        if (inst->model != NULL && same_parameters(inst, values)) {
            model = inst->model;
        } else if (create_model(inst, values, &model, where) != fmi2OK) {
            free_values(inst, values);
            return fmi2Error;  /* logged by create_model: the blob's parameters break a rule */
        }
        if (inst->d->model->state_size(model) != s.model_size) {
            fmu_text_append(&reason, "the model's state has ");
            fmu_text_append_integer(&reason, (long)s.model_size);
            fmu_text_append(&reason, " bytes, the model of its parameters ");
            fmu_text_append_integer(&reason, (long)inst->d->model->state_size(model));
            bad = 1;
        } else {
            bad = inst->d->model->check_state(model, s.model_state, (long)s.steps, &reason) != 0;
        }
        if (bad) {
            if (model != inst->model) {
                inst->d->model->destroy(&inst->allocator, model);
            }
            free_values(inst, values);
            return refuse_state(inst, where, reason.buffer);
        }
    }
    /* Everything checked: from here on nothing fails. */
    if (model != inst->model) {
        destroy_model(inst);
        inst->model = model;
    }
    free_values(inst, inst->values);
    inst->values = values;
    inst->mode = (fmu_mode)s.mode;
    inst->failed = (int)s.failed;
    memcpy(inst->failure, s.failure, s.failure_length);
    inst->failure[s.failure_length] = '\0';
    inst->steps = (long)s.steps;
    inst->start_time = s.start_time;
    inst->outputs_stale = 1;
    if (model != NULL) {
        inst->d->model->restore_state(model, s.model_state);
    }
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
    {
        char reason_buffer[MESSAGE_SIZE];
        fmu_text reason;
        parsed_state s;
        reason.buffer = reason_buffer;
        reason.size = sizeof reason_buffer;
        fmu_text_clear(&reason);
        if (parse_state(inst, (const unsigned char *)serializedState, size, &s, NULL, &reason) != 0) {
            return refuse_state(inst, "fmi2DeSerializeFMUstate", reason.buffer);
        }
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
