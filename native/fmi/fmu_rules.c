/* Parameter validation: the schema's rules (suspension_preview/core/schema.py) and the scenario's
 * cross-field rules (scenario.py), applied in the order and with the messages of the Python FMUs.
 * The rules and their order are generated into each FMU's fmu_variables.h.
 */
#include "fmu_framework.h"
#include "sp_errors.h"

#include <limits.h>
#include <math.h>
#include <string.h>

static void must_be(fmu_text *message, const char *name, const char *rule)
{
    fmu_text_clear(message);
    fmu_text_append(message, name);
    fmu_text_append(message, " must be ");
    fmu_text_append(message, rule);
    fmu_text_append(message, ", got ");
}

/* A number as errors.with_unit shows it: repr without a trailing ".0", then the unit (" s", or ""). */
static void append_number(fmu_text *message, double value, const char *unit)
{
    char buffer[FMU_REPR_SIZE];
    size_t n = fmu_repr_real(value, buffer);
    if (n >= 2 && buffer[n - 2] == '.' && buffer[n - 1] == '0') {
        n -= 2;
    }
    buffer[n] = '\0';
    fmu_text_append(message, buffer);
    fmu_text_append(message, unit);
}

static int is_finite(double value)
{
    return value == value && value != HUGE_VAL && value != -HUGE_VAL;
}

/* errors.real_number then errors.check_nonnegative of a length of time (s). */
static int check_nonnegative(const char *name, double value, fmu_text *message)
{
    if (!is_finite(value)) {
        must_be(message, name, "finite");
        fmu_text_append_real(message, value);
        return 1;
    }
    if (!(value >= 0.0)) {
        must_be(message, name, ">= 0 s");
        append_number(message, value, " s");
        return 1;
    }
    return 0;
}

int fmu_steps_of(const char *name, double duration, double sample_time, long *steps, fmu_text *message)
{
    /* The verdict is sp_steps_of's (the one definition, native/src/sp_errors.c); the message is Python's. */
    const sp_status status = sp_steps_of(name, duration, sample_time, LONG_MAX, steps, NULL);
    double ratio;
    if (status == SP_OK) {
        return 0;
    }
    if (status != SP_ERROR_OFF_GRID && check_nonnegative(name, duration, message) != 0) {
        return 1;
    }
    ratio = duration / sample_time;
    fmu_text_clear(message);
    fmu_text_append(message, name);
    fmu_text_append(message, " must be a whole number of samples of sample_time=");
    fmu_text_append_real(message, sample_time);
    fmu_text_append(message, " s, got ");
    fmu_text_append_real(message, duration);
    fmu_text_append(message, " s (");
    fmu_text_append_real(message, ratio);
    fmu_text_append(message, " samples)");
    return 1;
}

static char ascii_upper(char c)
{
    return (c >= 'a' && c <= 'z') ? (char)(c - 'a' + 'A') : c;
}

static int equal_folded(const char *a, const char *b)
{
    while (*a != '\0' && ascii_upper(*a) == ascii_upper(*b)) {
        ++a;
        ++b;
    }
    return *a == '\0' && *b == '\0';
}

const char *fmu_option_of(const fmu_rule *rule, const char *text)
{
    size_t i;
    for (i = 0; i < rule->option_count; ++i) {
        if (strcmp(text, rule->options[i]) == 0 || (rule->fold_case && equal_folded(text, rule->options[i]))) {
            return rule->options[i];
        }
    }
    return NULL;
}

static int check_rule(const fmu_variable *variable, fmu_value *value, fmu_text *message)
{
    const fmu_rule *rule = variable->rule;
    const char *option;
    switch (rule->kind) {
    case FMU_RULE_NUMBER: {
        const double x = value->real;
        int low_ok;
        if (rule->has_unset && x == rule->unset) {
            return 0;
        }
        if (!is_finite(x)) {
            must_be(message, variable->name, "finite");
            fmu_text_append_real(message, x);
            return 1;
        }
        low_ok = !rule->has_minimum || (rule->strict ? x > rule->minimum : x >= rule->minimum);
        if (!low_ok) {
            must_be(message, variable->name, rule->minimum_text);
            append_number(message, x, rule->unit);
            return 1;
        }
        if (rule->has_maximum && !(x <= rule->maximum)) {
            must_be(message, variable->name, rule->maximum_text);
            append_number(message, x, rule->unit);
            return 1;
        }
        return 0;
    }
    case FMU_RULE_SEED:
        if (!(value->integer >= rule->minimum && value->integer <= rule->maximum)) {
            must_be(message, variable->name, rule->text);
            fmu_text_append_integer(message, value->integer);
            return 1;
        }
        return 0;
    case FMU_RULE_CHOICE:
        option = fmu_option_of(rule, value->string);
        if (option != NULL) {
            memcpy(value->string, option, strlen(option)); /* the same length: stored as listed */
            return 0;
        }
        must_be(message, variable->name, rule->text);
        fmu_text_append_string_repr(message, value->string);
        return 1;
    case FMU_RULE_TEXT:
    case FMU_RULE_FLAG:
    case FMU_RULE_NONE:
    default:
        return 0;
    }
}

int fmu_validate(const fmu_variable *variables, size_t variable_count, const fmu_check *checks,
                 size_t check_count, fmu_value *values, unsigned sample_time_vr, fmu_text *message)
{
    size_t i;
    for (i = 0; i < check_count; ++i) {
        const fmu_check *check = &checks[i];
        const fmu_variable *variable = &variables[check->vr];
        long steps;
        if (check->vr >= variable_count) {
            continue;
        }
        switch (check->kind) {
        case FMU_CHECK_RULE:
            if (variable->rule != NULL && check_rule(variable, &values[check->vr], message) != 0) {
                return 1;
            }
            break;
        case FMU_CHECK_GRID:
            if (variable->rule != NULL && variable->rule->has_unset && values[check->vr].real == variable->rule->unset) {
                break;
            }
            if (fmu_steps_of(variable->name, values[check->vr].real, values[sample_time_vr].real, &steps,
                             message) != 0) {
                return 1;
            }
            break;
        case FMU_CHECK_REQUIRED:
            if (strcmp(values[check->other_vr].string, check->other_value) == 0 && values[check->vr].string[0] == '\0') {
                fmu_text_clear(message);
                fmu_text_append(message, check->message);
                fmu_text_append(message, ", got ");
                fmu_text_append_string_repr(message, values[check->vr].string);
                return 1;
            }
            break;
        case FMU_CHECK_ENUMERATION: /* applied by the framework before validation */
            break;
        }
    }
    return 0;
}
