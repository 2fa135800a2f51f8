/* A fuzz driver for one native FMU, linked with its sources (native/src, native/fmi and the
 * generated tables) and built with -fsanitize=address,undefined -fno-sanitize-recover=all, so
 * that any memory error, leak or undefined behaviour ends the run with a report.
 *
 *   fuzz_fmi SEED SEQUENCES RESOURCE_URI
 *
 * Each sequence (seeded from SEED and its number) makes random FMI calls on up to three instances
 * of the FMU: instantiate (with a wrong GUID now and then), parameters good and bad, setup, enter
 * and exit initialization, doStep with good, remainder and bad step sizes and times, inputs with
 * NaN, inf and 1e300, get and set of every variable type (and of references that do not exist),
 * get/set/free of FMU states, serialize and deserialize with mutated blobs (bit flips, truncation, extension, the body
 * changed with the length and checksum made valid again so that the field checks are what refuses
 * it, extreme values such as 1e8 and INT64_MAX written over 8-byte fields), reset, terminate and
 * freeInstance. It knows the FMU only through its variable table (fmu_this).
 *
 * It aborts (non-zero exit) if a call returns fmi2Fatal or fmi2Pending, if a state that was
 * refused changed the instance, or if a state set unchanged does not read back the same. At the
 * end it prints one line of counts: "sequences N calls N steps N restored N refused N".
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_framework.h"

#define MAX_INSTANCES 3
#define MAX_STATES 4
#define HEADER 32 /* magic, version, length, checksum: the checksum covers what follows */

typedef struct counts {
    long calls, steps, restored, refused;
} counts;

static counts totals;
static uint64_t rng_state;

static uint64_t next_random(void)
{
    uint64_t z = (rng_state += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}

static size_t below(size_t n)
{
    return n ? (size_t)(next_random() % n) : 0;
}

static int chance(double p)
{
    return (double)(next_random() >> 11) * 0x1.0p-53 < p;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    if (getenv("FUZZ_VERBOSE") != NULL) {
        fprintf(stderr, "log %d %s: %s\n", (int)status, category, message);
    }
}

static void *allocate(size_t count, size_t size)
{
    return calloc(count, size);
}

static void release(void *pointer)
{
    free(pointer);
}

static fmi2Status checked(fmi2Status status, const char *call)
{
    totals.calls += 1;
    if (status != fmi2OK && status != fmi2Warning && status != fmi2Discard && status != fmi2Error) {
        fprintf(stderr, "FUZZ FAILURE: %s returned %d\n", call, (int)status);
        abort();
    }
    return status;
}

/* --- the FMU's variables ------------------------------------------------------------------------- */

static long find_variable(const char *name)
{
    size_t i;
    for (i = 0; i < fmu_this.variable_count; ++i) {
        if (strcmp(fmu_this.variables[i].name, name) == 0) {
            return (long)i;
        }
    }
    return -1;
}

static const double WILD[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 0.0, -1.0, 5e-324, 1e8};
static char long_text[5001];
static const char *TEXTS[] = {"", "C", "c", "Q", "H", "bump", "random", "file", "profile.csv", "short.csv",
                              "/no/such.csv", "../profile.csv", long_text};

static void set_parameter(fmi2Component c, fmi2ValueReference vr, int good)
{
    const fmu_variable *v;
    if (vr >= fmu_this.variable_count) { /* a reference that is not there */
        const double x = 1.0;
        checked(fmi2SetReal(c, &vr, 1, &x), "fmi2SetReal");
        return;
    }
    v = &fmu_this.variables[vr];
    switch (v->type) {
    case FMU_REAL: {
        static const double FACTORS[] = {0.0, 0.5, 1.0, 2.0, 10.0, -1.0};
        const double x = good || chance(0.5) ? v->real_start * FACTORS[below(6)] : WILD[below(9)];
        checked(fmi2SetReal(c, &vr, 1, &x), "fmi2SetReal");
        break;
    }
    case FMU_INTEGER: {
        static const int VALUES[] = {-1, 0, 7, 2147483647, -2147483647 - 1, 12345};
        const int x = good ? (int)below(100) : VALUES[below(6)];
        checked(fmi2SetInteger(c, &vr, 1, &x), "fmi2SetInteger");
        break;
    }
    case FMU_BOOLEAN: {
        const int x = (int)below(3);
        checked(fmi2SetBoolean(c, &vr, 1, &x), "fmi2SetBoolean");
        break;
    }
    case FMU_STRING: {
        const char *x = good ? v->string_start : TEXTS[below(sizeof TEXTS / sizeof TEXTS[0])];
        checked(fmi2SetString(c, &vr, 1, &x), "fmi2SetString");
        break;
    }
    }
}

static void set_real_by_name(fmi2Component c, const char *name, double value)
{
    const long vr = find_variable(name);
    if (vr >= 0) {
        const fmi2ValueReference r = (fmi2ValueReference)vr;
        checked(fmi2SetReal(c, &r, 1, &value), "fmi2SetReal");
    }
}

static void set_string_by_name(fmi2Component c, const char *name, const char *value)
{
    const long vr = find_variable(name);
    if (vr >= 0) {
        const fmi2ValueReference r = (fmi2ValueReference)vr;
        checked(fmi2SetString(c, &r, 1, &value), "fmi2SetString");
    }
}

/* Parameters for a run: small rings and designs mostly, each road profile, a few bad values. */
static void choose_parameters(fmi2Component c)
{
    static const double DELAYS[] = {0.0, 0.01, 0.02, 0.03, 0.05};
    static const double PREVIEWS[] = {0.0, 0.02, 0.05, 0.1};
    static const char *const PROFILES[] = {"random", "bump", "file", "file"};
    size_t i, n;
    set_real_by_name(c, "controller.delay", DELAYS[below(5)]);
    set_real_by_name(c, "plant.delay", DELAYS[below(5)]);
    set_real_by_name(c, "controller.preview", PREVIEWS[below(4)]);
    {
        const char *profile = PROFILES[below(4)];
        set_string_by_name(c, "road.profile", profile);
        if (strcmp(profile, "file") == 0) {
            set_string_by_name(c, "road.path", chance(0.7) ? "profile.csv" : "short.csv");
        }
    }
    n = below(3);
    for (i = 0; i < n; ++i) {
        const size_t vr = below(fmu_this.variable_count);
        if (fmu_this.variables[vr].causality == FMU_PARAMETER) {
            set_parameter(c, (fmi2ValueReference)vr, chance(0.6));
        }
    }
}

static double sample_time(fmi2Component c)
{
    const fmi2ValueReference vr = fmu_this.sample_time_vr;
    double ts = 0.01;
    checked(fmi2GetReal(c, &vr, 1, &ts), "fmi2GetReal");
    return ts;
}

static void set_inputs(fmi2Component c)
{
    size_t i;
    for (i = 0; i < fmu_this.variable_count; ++i) {
        if (fmu_this.variables[i].causality == FMU_INPUT) {
            const fmi2ValueReference vr = (fmi2ValueReference)i;
            const double x = chance(0.9) ? ((double)below(2001) - 1000.0) * 1e-3 : WILD[below(9)];
            checked(fmi2SetReal(c, &vr, 1, &x), "fmi2SetReal");
        }
    }
}

/* Get every variable, by type, in one call each; and once a reference that is not there. */
static void get_everything(fmi2Component c)
{
    fmi2ValueReference vrs[256];
    double reals[256];
    int integers[256];
    fmi2String strings[256];
    int type;
    for (type = FMU_REAL; type <= FMU_STRING; ++type) {
        size_t i, n = 0;
        for (i = 0; i < fmu_this.variable_count && n < 256; ++i) {
            if ((int)fmu_this.variables[i].type == type) {
                vrs[n++] = (fmi2ValueReference)i;
            }
        }
        if (chance(0.1) && n < 256) {
            const size_t vr = chance(0.5) ? fmu_this.variable_count + below(5) : below(fmu_this.variable_count);
            vrs[n++] = (fmi2ValueReference)vr;
        }
        switch (type) {
        case FMU_REAL:
            checked(fmi2GetReal(c, vrs, n, reals), "fmi2GetReal");
            break;
        case FMU_INTEGER:
            checked(fmi2GetInteger(c, vrs, n, integers), "fmi2GetInteger");
            break;
        case FMU_BOOLEAN:
            checked(fmi2GetBoolean(c, vrs, n, integers), "fmi2GetBoolean");
            break;
        default:
            if (checked(fmi2GetString(c, vrs, n, strings), "fmi2GetString") == fmi2OK) {
                for (i = 0; i < n; ++i) {
                    (void)strlen(strings[i]);
                }
            }
            break;
        }
    }
}

/* --- states ------------------------------------------------------------------------------------- */

typedef struct blob {
    unsigned char *bytes;
    size_t size;
} blob;

static blob serialized(fmi2Component c, fmi2FMUstate state)
{
    blob b = {NULL, 0};
    size_t size = 0;
    if (checked(fmi2SerializedFMUstateSize(c, state, &size), "fmi2SerializedFMUstateSize") != fmi2OK) {
        return b;
    }
    b.bytes = (unsigned char *)malloc(size ? size : 1);
    if (b.bytes != NULL && checked(fmi2SerializeFMUstate(c, state, (fmi2Byte *)b.bytes, size),
                                   "fmi2SerializeFMUstate") == fmi2OK) {
        b.size = size;
    }
    return b;
}

/* The instance's current state as bytes (to check that a refused state changed nothing). */
static blob snapshot(fmi2Component c)
{
    fmi2FMUstate state = NULL;
    blob b = {NULL, 0};
    if (checked(fmi2GetFMUstate(c, &state), "fmi2GetFMUstate") == fmi2OK) {
        b = serialized(c, state);
        checked(fmi2FreeFMUstate(c, &state), "fmi2FreeFMUstate");
    }
    return b;
}

static int same(const blob *a, const blob *b)
{
    return a->size == b->size && (a->size == 0 || memcmp(a->bytes, b->bytes, a->size) == 0);
}

static void put_u64(unsigned char *at, uint64_t value)
{
    memcpy(at, &value, sizeof value);
}

static void make_valid(blob *b, int fix_length)
{
    if (b->size >= HEADER) {
        if (fix_length) {
            put_u64(b->bytes + 16, b->size);
        }
        put_u64(b->bytes + 24, (uint64_t)fmu_crc32(b->bytes + HEADER, b->size - HEADER));
    }
}

/* A copy of b mutated in one of several ways; *kept says it was left as it was. */
static blob mutated(const blob *b, int *kept)
{
    static const int64_t EXTREMES[] = {100000000, INT64_MAX, INT64_MIN, -1, 2147483648LL, 4294967296LL,
                                       0, 1, 2, 7, 100000001, 1023, 1024};
    blob m;
    size_t i, n;
    const size_t extra = 1 + below(64);
    m.size = b->size;
    m.bytes = (unsigned char *)malloc(b->size + extra);
    if (m.bytes == NULL) {
        m.size = 0;
        return m;
    }
    memcpy(m.bytes, b->bytes, b->size);
    *kept = 0;
    switch (below(8)) {
    case 0:
    case 1:
        *kept = 1;
        break;
    case 2: /* bit flips */
        n = 1 + below(8);
        for (i = 0; i < n && m.size > 0; ++i) {
            const size_t bit = below(m.size * 8);
            m.bytes[bit / 8] ^= (unsigned char)(1u << (bit % 8));
        }
        break;
    case 3: /* truncation, the length and checksum made to fit now and then (a 64-byte blob among them) */
        m.size = chance(0.3) ? (m.size < 64 ? m.size : 64) : below(m.size);
        if (chance(0.6)) {
            make_valid(&m, 1);
        }
        break;
    case 4: /* extension */
        for (i = 0; i < extra; ++i) {
            m.bytes[m.size + i] = (unsigned char)below(256);
        }
        m.size += extra;
        if (chance(0.6)) {
            make_valid(&m, 1);
        }
        break;
    case 5: /* body bytes changed, checksum recomputed */
        n = 1 + below(4);
        for (i = 0; i < n && m.size > HEADER; ++i) {
            m.bytes[HEADER + below(m.size - HEADER)] = (unsigned char)below(256);
        }
        make_valid(&m, 0);
        break;
    default: /* an extreme integer or a wild double over one 8-byte field, checksum recomputed */
        n = 1 + (chance(0.2) ? below(3) : 0);
        for (i = 0; i < n && m.size >= HEADER + 8; ++i) {
            const size_t at = HEADER + 8 * below((m.size - HEADER) / 8);
            if (chance(0.75)) {
                put_u64(m.bytes + at, (uint64_t)EXTREMES[below(sizeof EXTREMES / sizeof EXTREMES[0])]);
            } else {
                const double x = WILD[below(9)];
                memcpy(m.bytes + at, &x, sizeof x);
            }
        }
        make_valid(&m, 0);
        break;
    }
    return m;
}

/* --- one sequence ------------------------------------------------------------------------------- */

typedef struct slot {
    fmi2Component c;
    fmi2FMUstate states[MAX_STATES];
    long step;  /* communication points counted by the driver */
} slot;

static const fmi2CallbackFunctions CALLBACKS = {logger, allocate, release, NULL, NULL};
static const fmi2CallbackFunctions LIBC_CALLBACKS = {logger, NULL, NULL, NULL, NULL};

static void free_slot(slot *s)
{
    size_t i;
    if (s->c == NULL) {
        return;
    }
    for (i = 0; i < MAX_STATES; ++i) {
        checked(fmi2FreeFMUstate(s->c, &s->states[i]), "fmi2FreeFMUstate");
    }
    fmi2FreeInstance(s->c);
    memset(s, 0, sizeof *s);
}

static void bring_up(slot *s)
{
    checked(fmi2SetupExperiment(s->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    checked(fmi2EnterInitializationMode(s->c), "fmi2EnterInitializationMode");
    choose_parameters(s->c);
    checked(fmi2ExitInitializationMode(s->c), "fmi2ExitInitializationMode");
    s->step = 0;
}

/* Set a state (held or deserialized from a mutated blob) on s and check what the instance became. */
static void set_state(slot *s, fmi2FMUstate state, const blob *expected)
{
    blob before = snapshot(s->c), after;
    const fmi2Status status = checked(fmi2SetFMUstate(s->c, state), "fmi2SetFMUstate");
    after = snapshot(s->c);
    if (status == fmi2OK) {
        totals.restored += 1;
        if (expected != NULL && !same(&after, expected)) {
            fprintf(stderr, "FUZZ FAILURE: a state set unchanged reads back otherwise\n");
            abort();
        }
    } else {
        totals.refused += 1;
        if (!same(&before, &after)) {
            fprintf(stderr, "FUZZ FAILURE: a refused state changed the instance\n");
            abort();
        }
    }
    free(before.bytes);
    free(after.bytes);
}

static void one_sequence(const char *resources)
{
    slot slots[MAX_INSTANCES];
    const size_t ops = 20 + below(100);
    size_t op;
    memset(slots, 0, sizeof slots);
    for (op = 0; op < ops; ++op) {
        slot *s = &slots[below(MAX_INSTANCES)];
        slot *other = &slots[below(MAX_INSTANCES)];
        fmi2FMUstate *held = &s->states[below(MAX_STATES)];
        const size_t what = below(20);
        if (s->c == NULL) {
            const int good = chance(0.95);
            s->c = fmi2Instantiate("fuzz", fmi2CoSimulation, good ? fmu_this.guid : "{not-this-guid}",
                                   chance(0.9) ? resources : "http://example.com/x", chance(0.8) ? &CALLBACKS
                                                                                             : &LIBC_CALLBACKS,
                                   fmi2False, chance(0.3) ? fmi2True : fmi2False);
            totals.calls += 1;
            if (s->c != NULL && chance(0.8)) {
                bring_up(s);
            }
            continue;
        }
        switch (what) {
        case 0:
            free_slot(s);
            break;
        case 1:
            checked(fmi2Reset(s->c), "fmi2Reset");
            if (chance(0.7)) {
                bring_up(s);
            }
            break;
        case 2:
            checked(fmi2Terminate(s->c), "fmi2Terminate");
            break;
        case 3: {
            static const double STARTS[] = {0.0, 1.5, NAN, INFINITY};
            checked(fmi2SetupExperiment(s->c, fmi2False, 0.0, STARTS[below(4)], fmi2False, 0.0), "fmi2SetupExperiment");
            checked(fmi2EnterInitializationMode(s->c), "fmi2EnterInitializationMode");
            break;
        }
        case 4:
            set_parameter(s->c, (fmi2ValueReference)below(fmu_this.variable_count + 2), chance(0.5));
            checked(fmi2ExitInitializationMode(s->c), "fmi2ExitInitializationMode");
            break;
        case 5:
        case 6:
        case 7:
        case 8: { /* a run of steps */
            const size_t n = 1 + below(40);
            size_t k;
            for (k = 0; k < n; ++k) {
                const double ts = sample_time(s->c);
                static const double BAD[] = {2.0, 0.0, -1.0, NAN, INFINITY, 1e300};
                static const double REMAINDER[] = {1e-13, 1e-7};
                const double h = chance(0.95) ? ts : chance(0.5) ? ts * REMAINDER[below(2)] : ts * BAD[below(6)];
                double t = (double)s->step * ts;
                /* the FMU's own time (it differs from s->step after a restored state), now and then off */
                (void)fmi2GetRealStatus(s->c, fmi2LastSuccessfulTime, &t);
                t += chance(0.03) ? ts : 0.0;
                set_inputs(s->c);
                if (checked(fmi2DoStep(s->c, t, h, fmi2True), "fmi2DoStep") == fmi2OK) {
                    s->step += 1;
                    totals.steps += 1;
                }
                if (chance(0.3)) {
                    get_everything(s->c);
                }
            }
            break;
        }
        case 9:
            get_everything(s->c);
            break;
        case 10:
        case 11:
            checked(fmi2GetFMUstate(s->c, held), "fmi2GetFMUstate");
            break;
        case 12:
            if (*held != NULL) {
                set_state(chance(0.8) ? s : (other->c != NULL ? other : s), *held, NULL);
            }
            break;
        case 13:
            checked(fmi2FreeFMUstate(s->c, held), "fmi2FreeFMUstate");
            break;
        case 14:
        case 15:
        case 16: { /* serialize, mutate, deserialize (into a slot held or new), set */
            fmi2FMUstate state = NULL;
            blob b, m;
            int kept = 0;
            if (checked(fmi2GetFMUstate(s->c, &state), "fmi2GetFMUstate") != fmi2OK) {
                break;
            }
            b = serialized(s->c, state);
            checked(fmi2FreeFMUstate(s->c, &state), "fmi2FreeFMUstate");
            if (b.bytes == NULL) {
                break;
            }
            if (chance(0.1) && b.size > 0) { /* a buffer too small */
                checked(fmi2SerializeFMUstate(s->c, *held != NULL ? *held : NULL, (fmi2Byte *)b.bytes, b.size / 2),
                        "fmi2SerializeFMUstate");
            }
            m = mutated(&b, &kept);
            {
                slot *target = chance(0.8) || other->c == NULL ? s : other;
                fmi2FMUstate *into = chance(0.5) ? &target->states[below(MAX_STATES)] : &state;
                const fmi2Status status =
                    checked(fmi2DeSerializeFMUstate(target->c, (const fmi2Byte *)m.bytes, m.size, into),
                            "fmi2DeSerializeFMUstate");
                if (status == fmi2OK && *into != NULL) {
                    set_state(target, *into, kept && target == s ? &m : NULL);
                } else if (status != fmi2OK) {
                    totals.refused += 1;
                }
                if (into == &state) {
                    checked(fmi2FreeFMUstate(target->c, &state), "fmi2FreeFMUstate");
                }
            }
            free(b.bytes);
            free(m.bytes);
            break;
        }
        case 17: {
            fmi2Status st;
            fmi2Real r;
            fmi2Boolean flag;
            checked(fmi2GetStatus(s->c, fmi2DoStepStatus, &st), "fmi2GetStatus");
            checked(fmi2GetRealStatus(s->c, fmi2LastSuccessfulTime, &r), "fmi2GetRealStatus");
            checked(fmi2GetBooleanStatus(s->c, fmi2Terminated, &flag), "fmi2GetBooleanStatus");
            break;
        }
        case 18: {
            static const char *CATEGORIES[] = {"logAll", "logStatusError", "noSuchCategory"};
            const fmi2String category = CATEGORIES[below(3)];
            checked(fmi2SetDebugLogging(s->c, chance(0.5) ? fmi2True : fmi2False, 1, &category),
                    "fmi2SetDebugLogging");
            break;
        }
        default:
            set_inputs(s->c);
            break;
        }
    }
    for (op = 0; op < MAX_INSTANCES; ++op) {
        free_slot(&slots[op]);
    }
}

int main(int argc, char **argv)
{
    unsigned long seed, sequences, i;
    if (argc != 4) {
        fprintf(stderr, "usage: %s SEED SEQUENCES RESOURCE_URI\n", argv[0]);
        return 2;
    }
    seed = strtoul(argv[1], NULL, 10);
    sequences = strtoul(argv[2], NULL, 10);
    memset(long_text, 'x', sizeof long_text - 1);
    for (i = 0; i < sequences; ++i) {
        rng_state = (uint64_t)seed * UINT64_C(1000003) + i;
        one_sequence(argv[3]);
    }
    printf("sequences %lu calls %ld steps %ld restored %ld refused %ld\n", sequences, totals.calls, totals.steps,
           totals.restored, totals.refused);
    return 0;
}
