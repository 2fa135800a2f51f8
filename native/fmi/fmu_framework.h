/* The FMI 2.0 co-simulation framework shared by the native FMUs: its tables and the model interface.
 *
 * The framework (fmu_framework.c) implements every fmi2 function once: the state machine, the
 * variable access by value reference, the parameter validation, the logging, the memory through
 * the host's callbacks and the FMU state. A model supplies only its equations through an
 * fmu_model (below). Each FMU's variable table, validation order and start values are generated
 * from the project's parameter schema into fmu_config.h and fmu_variables.c
 * (suspension_preview/fmi/native_tables.py); nothing here knows a parameter by name.
 *
 * Value references are the indices 0 .. count-1 of the variable table, in model-description
 * order, so one array of fmu_value indexed by value reference holds every value.
 */
#ifndef FMU_FRAMEWORK_H
#define FMU_FRAMEWORK_H

#include <stddef.h>

#include "sp_alloc.h"

/* --- the variable table (generated) ---------------------------------------------------------- */

typedef enum fmu_type { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN, FMU_STRING } fmu_type;

typedef enum fmu_causality {
    FMU_PARAMETER,            /* fixed: settable until fmi2ExitInitializationMode */
    FMU_CALCULATED_PARAMETER, /* computed by the model at initialization, fixed afterwards */
    FMU_INPUT,
    FMU_OUTPUT
} fmu_causality;

/* One value; strings are owned by the instance (copies allocated through the host). */
typedef union fmu_value {
    double real;
    int integer;
    int boolean;
    char *string;
} fmu_value;

typedef enum fmu_rule_kind {
    FMU_RULE_NONE,   /* not a parameter */
    FMU_RULE_NUMBER, /* finite, within [minimum, maximum], minimum excluded if strict */
    FMU_RULE_SEED,   /* a whole number within [minimum, maximum] */
    FMU_RULE_CHOICE, /* one of options (compared without ASCII case if fold_case) */
    FMU_RULE_TEXT,   /* any string */
    FMU_RULE_FLAG    /* true or false */
} fmu_rule_kind;

/* A parameter's rule, as the schema declares it (suspension_preview/core/schema.py), generated into
 * fmu_variables.c. The texts complete "<key> must be ...": minimum_text (">= 10 kg") and
 * maximum_text ("<= 10000 kg") for a number, whose value a message shows followed by unit (" kg",
 * "" for a dimensionless one); text for the other kinds ("a whole number from 0 to 2147483647",
 * "one of A-H"). A seed's bounds are minimum and maximum too. */
typedef struct fmu_rule {
    fmu_rule_kind kind;
    const char *text;
    int has_minimum;
    double minimum;
    int strict;
    const char *minimum_text;
    int has_maximum;
    double maximum;
    const char *maximum_text;
    const char *unit;            /* " kg", or "" */
    const char *const *options;  /* FMU_RULE_CHOICE */
    size_t option_count;
    int fold_case;
    int has_unset;               /* this value means "unset" (schema fmu_none) and is not checked */
    double unset;
} fmu_rule;

typedef struct fmu_variable {
    const char *name;
    fmu_type type;
    fmu_causality causality;
    double real_start;
    int integer_start;           /* Integer and Boolean */
    const char *string_start;
    const fmu_rule *rule;        /* NULL unless a parameter */
} fmu_variable;

typedef enum fmu_check_kind {
    FMU_CHECK_RULE,     /* the rule of variable vr */
    FMU_CHECK_GRID,     /* variable vr on the grid of the sample time */
    FMU_CHECK_REQUIRED, /* the string vr must not be empty when string other_vr equals other_value */
    FMU_CHECK_ENUMERATION /* the Integer vr is the Enumeration twin of the Choice string other_vr (applied
                           * before the other checks: a twin set to an item other than its start writes
                           * its option into the string, unless the string is set to another option too,
                           * refused with message after "<twin> = <item> (<option>) and <key> = '<s>' ") */
} fmu_check_kind;

/* One step of the validation (generated in the Python scenario's order; the first failure wins). */
typedef struct fmu_check {
    fmu_check_kind kind;
    unsigned vr;
    unsigned other_vr;
    const char *other_value;
    const char *message;         /* FMU_CHECK_REQUIRED: the message before ", got <value>"; see above */
} fmu_check;

/* --- messages ---------------------------------------------------------------------------------- */

/* A bounded text being written: appends truncate silently and the text stays NUL-terminated. */
typedef struct fmu_text {
    char *buffer;
    size_t size;   /* bytes available, > 0 */
    size_t length;
} fmu_text;

void fmu_text_clear(fmu_text *text);
void fmu_text_append(fmu_text *text, const char *string);
void fmu_text_append_real(fmu_text *text, double value);       /* Python repr(): 0.055, 1e-05 */
void fmu_text_append_integer(fmu_text *text, long value);
void fmu_text_append_string_repr(fmu_text *text, const char *string); /* Python repr(): 'Q' */

/* --- the model interface --------------------------------------------------------------------- */

/* What a model's create and step return. */
typedef enum fmu_model_status {
    FMU_MODEL_OK = 0,
    FMU_MODEL_WARNING,  /* done; message holds a warning for the log (a first dropout, say) */
    FMU_MODEL_FAILED    /* not done; message says why (fmi2Error at initialization, fmi2Discard in a step) */
} fmu_model_status;

/* What a native FMU's model supplies. values is indexed by value reference; parameters in it have
 * passed their rules when create is called. Only create (at initialization) may allocate; no
 * function logs: failures and warnings are written into message, which the framework logs. */
typedef struct fmu_model {
    /* The model at t_0 from the parameter values; resource_dir (may be NULL) is the FMU's
     * resources folder as a file system path. */
    fmu_model_status (*create)(const sp_allocator *allocator, const fmu_value *values, const char *resource_dir,
                               void **model, fmu_text *message);
    void (*destroy)(const sp_allocator *allocator, void *model);
    /* Write the outputs (and calculated parameters) at the current communication point into
     * values, from the inputs in values. */
    void (*outputs)(void *model, fmu_value *values);
    /* Advance one sample with the inputs in values; never allocates. */
    fmu_model_status (*step)(void *model, const fmu_value *values, fmu_text *message);
    /* The evolving state as a flat blob of state_size bytes, a multiple of 8 (restored into a
     * model created from the same parameters). check_state validates a blob of state_size bytes
     * against this model's design (ring heads within its buffers, counters equal to steps, the FMU's
     * count of completed steps, generator states usable) without changing anything: 0, or -1 with
     * message naming the field, its value and the rule. restore_state is called only on a blob that
     * check_state accepted. */
    size_t (*state_size)(const void *model);
    void (*save_state)(const void *model, unsigned char *blob);
    int (*check_state)(const void *model, const unsigned char *blob, long steps, fmu_text *message);
    void (*restore_state)(void *model, const unsigned char *blob);
} fmu_model;

/* One FMU: its identity, its generated tables and its model (fmu_variables.c, generated). */
typedef struct fmu_description {
    const char *model_identifier;
    const char *guid;
    const char *kind;                 /* "controller", "plant" or "road": the prefix of parameter messages */
    const fmu_variable *variables;
    size_t variable_count;
    const fmu_check *checks;
    size_t check_count;
    unsigned sample_time_vr;
    long max_steps;                   /* errors.MAX_STEPS: the longest run, in samples */
    double step_tolerance;            /* scenario.STEP_TOLERANCE: a sample's step, the time's check */
    double remainder_fraction;        /* scenario.REMAINDER_FRACTION: a remainder step, of Ts */
    const fmu_model *model;
} fmu_description;

extern const fmu_description fmu_this;

/* --- helpers for models and tests ------------------------------------------------------------- */

/* errors.steps_of: duration / sample_time as a whole number of samples, by sp_steps_of (to 1e-9
 * relative, to the ratio or to one sample). Returns 0 and sets *steps, or writes Python's message
 * "<name> must be a whole number of samples of sample_time=0.01 s, got 0.055 s (5.5 samples)". */
int fmu_steps_of(const char *name, double duration, double sample_time, long *steps, fmu_text *message);

/* Check the parameters in values against the rules, in the order of checks; a Choice given in
 * another case is rewritten in place as its option. Returns 0, or 1 with the message written. */
int fmu_validate(const fmu_variable *variables, size_t variable_count, const fmu_check *checks,
                 size_t check_count, fmu_value *values, unsigned sample_time_vr, fmu_text *message);

/* The option of a Choice rule that text is (compared without ASCII case if the rule folds case), or
 * NULL. */
const char *fmu_option_of(const fmu_rule *rule, const char *text);

/* A resource location URI (file:///p, file:/p, file://host/p, percent-encoded) as a file system
 * path: written into path (size bytes); windows != 0 applies the Windows forms (file:///C:/p is
 * C:/p, file://host/p is //host/p as a UNC path). Returns 0, or -1 for a URI that is not a file
 * URI, a bad percent escape or a path longer than size - 1. */
int fmu_uri_to_path(const char *uri, int windows, char *path, size_t size);

/* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as zlib.crc32) of size bytes. */
unsigned long fmu_crc32(const unsigned char *bytes, size_t size);

/* Python's repr() of a float into buffer (at least FMU_REPR_SIZE bytes); returns the length. */
#define FMU_REPR_SIZE 32
size_t fmu_repr_real(double value, char *buffer);

#endif
