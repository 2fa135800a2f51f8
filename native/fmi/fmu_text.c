/* Messages: bounded text and Python's repr() of floats and strings, so that a native FMU's
 * messages read exactly as the Python FMU's ("vehicle.sprung_mass must be > 0, got -250.0").
 *
 * repr() of a float is the shortest decimal string that reads back as the same double (and, of
 * those, the one nearest to it), in fixed notation for exponents -4 .. 15 and in scientific
 * notation otherwise (1e-05, 1e+16). The digits come from snprintf("%.*e"), which is correctly
 * rounded; the decimal separator of the C library's current locale is only read, never written.
 */
#include "fmu_framework.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void fmu_text_clear(fmu_text *text)
{
    text->length = 0;
    text->buffer[0] = '\0';
}

static void append_bytes(fmu_text *text, const char *bytes, size_t count)
{
    size_t room = text->size - 1 - text->length;
    if (count > room) {
        count = room;
    }
    memcpy(text->buffer + text->length, bytes, count);
    text->length += count;
    text->buffer[text->length] = '\0';
}

void fmu_text_append(fmu_text *text, const char *string)
{
    append_bytes(text, string, strlen(string));
}

void fmu_text_append_integer(fmu_text *text, long value)
{
    char digits[24];
    size_t n = 0;
    unsigned long magnitude = value < 0 ? 0UL - (unsigned long)value : (unsigned long)value;
    do {
        digits[sizeof digits - 1 - n++] = (char)('0' + magnitude % 10);
        magnitude /= 10;
    } while (magnitude != 0);
    if (value < 0) {
        digits[sizeof digits - 1 - n++] = '-';
    }
    append_bytes(text, digits + sizeof digits - n, n);
}

void fmu_text_append_real(fmu_text *text, double value)
{
    char buffer[FMU_REPR_SIZE];
    size_t n = fmu_repr_real(value, buffer);
    append_bytes(text, buffer, n);
}

void fmu_text_append_string_repr(fmu_text *text, const char *string)
{
    /* Python quotes with ' unless the string holds ' and no ". */
    char quote = (strchr(string, '\'') != NULL && strchr(string, '"') == NULL) ? '"' : '\'';
    const unsigned char *p;
    append_bytes(text, &quote, 1);
    for (p = (const unsigned char *)string; *p != '\0'; ++p) {
        char escaped[5];
        if (*p == '\\' || *p == (unsigned char)quote) {
            escaped[0] = '\\';
            escaped[1] = (char)*p;
            append_bytes(text, escaped, 2);
        } else if (*p == '\n' || *p == '\r' || *p == '\t') {
            escaped[0] = '\\';
            escaped[1] = *p == '\n' ? 'n' : (*p == '\r' ? 'r' : 't');
            append_bytes(text, escaped, 2);
        } else if (*p < 0x20 || *p == 0x7f) {
            static const char hex[] = "0123456789abcdef";
            escaped[0] = '\\';
            escaped[1] = 'x';
            escaped[2] = hex[*p >> 4];
            escaped[3] = hex[*p & 15];
            append_bytes(text, escaped, 4);
        } else {
            append_bytes(text, (const char *)p, 1);
        }
    }
    append_bytes(text, &quote, 1);
}

/* --- repr of a float --------------------------------------------------------------------------- */

/* Significant digits and decimal exponent of value > 0 printed with count digits:
 * value ~ d0.d1d2... x 10^exponent. Returns 0, or -1 if the output was not understood. */
static int scientific_digits(double value, int count, char *digits, int *exponent, char *printed,
                             size_t printed_size)
{
    const char *p;
    int n = 0;
    snprintf(printed, printed_size, "%.*e", count - 1, value);
    for (p = printed; *p != '\0' && *p != 'e' && *p != 'E'; ++p) {
        if (*p >= '0' && *p <= '9' && n < count) {
            digits[n++] = *p;
        }
    }
    if (n != count || (*p != 'e' && *p != 'E')) {
        return -1;
    }
    digits[n] = '\0';
    *exponent = atoi(p + 1);
    return 0;
}

/* The locale's text for digits d0 d1... x 10^exponent, as strtod reads it: d0<sep>d1...e<exp>,
 * with the separator copied from a number the C library printed. */
static void locale_number(const char *digits, int exponent, const char *separator, char *out, size_t size)
{
    size_t n = strlen(digits);
    if (n == 1) {
        snprintf(out, size, "%ce%d", digits[0], exponent);
    } else {
        snprintf(out, size, "%c%s%se%d", digits[0], separator, digits + 1, exponent);
    }
}

/* Shortest round-trip digits of value > 0 (finite): the digits (no trailing zeros) and exponent. */
static void shortest_digits(double value, char *digits, int *exponent)
{
    char separator[8] = ".";
    char printed[64];
    char candidate[64];
    int count;
    {
        /* The separator is what the C library puts between 1 and 5 in 1.5. */
        char sample[16];
        const char *a, *b;
        snprintf(sample, sizeof sample, "%.1e", 1.5);
        a = strchr(sample, '1');
        b = strchr(sample, '5');
        if (a != NULL && b != NULL && b > a + 1 && (size_t)(b - a - 1) < sizeof separator) {
            memcpy(separator, a + 1, (size_t)(b - a - 1));
            separator[b - a - 1] = '\0';
        }
    }
    for (count = 1; count <= 17; ++count) {
        int e;
        double back;
        if (scientific_digits(value, count, digits, &e, printed, sizeof printed) != 0) {
            continue;
        }
        back = strtod(printed, NULL);
        if (back == value) {
            *exponent = e;
            break;
        }
        if (back < value) {
            /* The nearest count-digit number fell outside the narrow half of the rounding
             * interval (below a power of two); the next one up may lie inside the wide half. */
            int i = count - 1;
            while (i >= 0 && digits[i] == '9') {
                digits[i--] = '0';
            }
            if (i >= 0) {
                digits[i] += 1;
            } else {
                digits[0] = '1';
                e += 1;
            }
            locale_number(digits, e, separator, candidate, sizeof candidate);
            if (strtod(candidate, NULL) == value) {
                *exponent = e;
                break;
            }
        }
    }
    if (count > 17) { /* unreachable for a correctly rounding C library: 17 digits always round-trip */
        scientific_digits(value, 17, digits, exponent, printed, sizeof printed);
    }
    count = (int)strlen(digits);
    while (count > 1 && digits[count - 1] == '0') {
        digits[--count] = '\0';
    }
}

size_t fmu_repr_real(double value, char *buffer)
{
    char digits[24];
    int exponent = 0;
    size_t n = 0;
    size_t count, i;
    if (value != value) {
        strcpy(buffer, "nan");
        return 3;
    }
    if (signbit(value)) {
        buffer[n++] = '-';
        value = -value;
    }
    if (isinf(value)) {
        strcpy(buffer + n, "inf");
        return n + 3;
    }
    if (value == 0.0) {
        strcpy(buffer + n, "0.0");
        return n + 3;
    }
    shortest_digits(value, digits, &exponent);
    count = strlen(digits);
    if (exponent < -4 || exponent >= 16) {
        int magnitude = exponent < 0 ? -exponent : exponent;
        buffer[n++] = digits[0];
        if (count > 1) {
            buffer[n++] = '.';
            memcpy(buffer + n, digits + 1, count - 1);
            n += count - 1;
        }
        buffer[n++] = 'e';
        buffer[n++] = exponent < 0 ? '-' : '+';
        if (magnitude >= 100) {
            buffer[n++] = (char)('0' + magnitude / 100);
        }
        buffer[n++] = (char)('0' + magnitude / 10 % 10);
        buffer[n++] = (char)('0' + magnitude % 10);
    } else if (exponent < 0) {
        buffer[n++] = '0';
        buffer[n++] = '.';
        for (i = 0; i < (size_t)(-exponent - 1); ++i) {
            buffer[n++] = '0';
        }
        memcpy(buffer + n, digits, count);
        n += count;
    } else {
        size_t whole = (size_t)exponent + 1;
        for (i = 0; i < whole; ++i) {
            buffer[n++] = i < count ? digits[i] : '0';
        }
        buffer[n++] = '.';
        if (count > whole) {
            memcpy(buffer + n, digits + whole, count - whole);
            n += count - whole;
        } else {
            buffer[n++] = '0';
        }
    }
    buffer[n] = '\0';
    return n;
}
