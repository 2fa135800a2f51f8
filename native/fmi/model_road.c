/* The road FMU's model: a random ISO 8608 road (the core's own seeded generator), the bump of
 * eq. 53, or a measured profile read from a CSV file (road.path: absolute, or relative to the
 * FMU's resources), with the look-ahead sensor (sp_road_with_lookahead).
 *
 * At t_k it shows z0(k), the mean rate w1(k) over [t_k, t_k+1] and yw(k) = w1(k + Np) + eta(k).
 * The profile file's rules, grammar and limits are written once, in the module docstring of
 * suspension_preview/core/road_profile.py; read_profile and check_profile follow it, with its messages.
 */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L /* open, fstat, O_NONBLOCK */
#endif
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#ifdef _WIN32
#include <io.h>
#else
#include <unistd.h>
#endif

#include "fmu_config.h"
#include "fmu_models.h"

typedef struct road_model {
    sp_road_with_lookahead road;
    char path[FMU_PATH_SIZE];
} road_model;

static void destroy(const sp_allocator *allocator, void *model)
{
    road_model *m = (road_model *)model;
    sp_road_with_lookahead_free(&m->road, allocator);
    sp_release(allocator, m);
}

/* A growing table of distance, height pairs through the host's allocator. */
typedef struct table {
    double *rows;  /* 2 x capacity: distance, height interleaved */
    size_t count, capacity;
} table;

static int table_add(table *t, const sp_allocator *allocator, double distance, double height)
{
    if (t->count == t->capacity) {
        const size_t capacity = t->capacity ? 2 * t->capacity : 256;
        double *rows = sp_allocate_doubles(allocator, 2 * capacity);
        if (rows == NULL) {
            return -1;
        }
        if (t->rows != NULL) {
            memcpy(rows, t->rows, 2 * t->count * sizeof(double));
            sp_release(allocator, t->rows);
        }
        t->rows = rows;
        t->capacity = capacity;
    }
    t->rows[2 * t->count] = distance;
    t->rows[2 * t->count + 1] = height;
    t->count += 1;
    return 0;
}

static void profile_where(fmu_text *message, const char *path)
{
    fmu_text_append(message, "road profile in ");
    fmu_text_append(message, path);
}

static int is_blank(char c)
{
    return c == ' ' || c == '\t';
}

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

/* Whether [p, end) is one decimal number with optional blanks around it (road_profile.py's _DECIMAL). */
static int is_decimal(const char *p, const char *end)
{
    int digits = 0;
    while (p < end && is_blank(*p)) {
        ++p;
    }
    while (end > p && is_blank(end[-1])) {
        --end;
    }
    if (p < end && (*p == '+' || *p == '-')) {
        ++p;
    }
    for (; p < end && is_digit(*p); ++p) {
        digits = 1;
    }
    if (p < end && *p == '.') {
        for (++p; p < end && is_digit(*p); ++p) {
            digits = 1;
        }
    }
    if (!digits) {
        return 0;
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
        ++p;
        if (p < end && (*p == '+' || *p == '-')) {
            ++p;
        }
        if (!(p < end && is_digit(*p))) {
            return 0;
        }
        while (p < end && is_digit(*p)) {
            ++p;
        }
    }
    return p == end;
}

/* The value of a decimal field [p, end) (is_decimal holds): strtod on the file's own copy, the
 * byte after the field made a NUL and '.' made the locale's decimal separator. */
static double decimal_value(char *p, char *end)
{
    const char point = localeconv()->decimal_point[0];
    char *q;
    *end = '\0'; /* a comma, CR, LF or the NUL after the file: never part of the next field */
    if (point != '.' && point != '\0') {
        for (q = p; q < end; ++q) {
            if (*q == '.') {
                *q = point;
            }
        }
    }
    return strtod(p, NULL);
}

/* The field [p, end) as road_profile.py's _field_text shows it: blanks around it removed, its first
 * FMU_PROFILE_FIELD_SHOWN bytes quoted, bytes outside printable ASCII as \xNN, "..." after. */
static void append_field(fmu_text *message, const char *p, const char *end)
{
    static const char hex[] = "0123456789abcdef";
    const char *stop;
    while (p < end && is_blank(*p)) {
        ++p;
    }
    while (end > p && is_blank(end[-1])) {
        --end;
    }
    stop = end - p > FMU_PROFILE_FIELD_SHOWN ? p + FMU_PROFILE_FIELD_SHOWN : end;
    fmu_text_append(message, "'");
    for (; p < stop; ++p) {
        const unsigned char c = (unsigned char)*p;
        char shown[5] = {0};
        if (c == '\'' || c == '\\') {
            shown[0] = '\\';
            shown[1] = (char)c;
        } else if (c >= 0x20 && c < 0x7f) {
            shown[0] = (char)c;
        } else {
            shown[0] = '\\';
            shown[1] = 'x';
            shown[2] = hex[c >> 4];
            shown[3] = hex[c & 15];
        }
        fmu_text_append(message, shown);
    }
    fmu_text_append(message, "'");
    if (stop < end) {
        fmu_text_append(message, "...");
    }
}

static void refuse_path(fmu_text *message, const char *rule, const char *path)
{
    fmu_text_clear(message);
    fmu_text_append(message, "road.path must name ");
    fmu_text_append(message, rule);
    fmu_text_append(message, ", got ");
    fmu_text_append_string_repr(message, path);
}

/* An open, fstat or read that failed with error: an existing file for ENOENT, else a readable one. */
static void refuse_unreadable(fmu_text *message, const char *path, int error)
{
    refuse_path(message, error == ENOENT ? "an existing file" : "a readable file", path);
    if (error != ENOENT) {
        fmu_text_append(message, " (");
        fmu_text_append(message, strerror(error));
        fmu_text_append(message, ")");
    }
}

/* A file over one of the limits: "road profile <path> <what>". */
static void refuse_profile(fmu_text *message, const char *path, const char *what)
{
    fmu_text_clear(message);
    fmu_text_append(message, "road profile ");
    fmu_text_append(message, path);
    fmu_text_append(message, what);
}

static void refuse_row(fmu_text *message, const char *path, long number)
{
    refuse_profile(message, path, ": row ");
    fmu_text_append_integer(message, number);
    fmu_text_append(message, " must be two numbers (distance, height)");
}

#ifdef _WIN32
typedef struct _stat64 file_status;
#define open_profile(path) _open((path), _O_RDONLY | _O_BINARY)
#define status_of _fstat64
#define read_bytes(fd, buffer, count) _read((fd), (buffer), (unsigned)(count))
#define close_file _close
#define IS_REGULAR(mode) (((mode) & _S_IFMT) == _S_IFREG)
#else
typedef struct stat file_status;
#define open_profile(path) open((path), O_RDONLY | O_NONBLOCK)
#define status_of fstat
#define read_bytes read
#define close_file close
#define IS_REGULAR(mode) S_ISREG(mode)
#endif

/* What a file that is not a regular one is, in road_profile.py's words. */
static const char *file_kind(const file_status *st)
{
#ifndef _WIN32
    if (S_ISDIR(st->st_mode)) {
        return "a directory";
    }
    if (S_ISFIFO(st->st_mode)) {
        return "a FIFO";
    }
    if (S_ISCHR(st->st_mode)) {
        return "a character device";
    }
    if (S_ISBLK(st->st_mode)) {
        return "a block device";
    }
    if (S_ISSOCK(st->st_mode)) {
        return "a socket";
    }
#else
    if ((st->st_mode & _S_IFMT) == _S_IFDIR) {
        return "a directory";
    }
    if ((st->st_mode & _S_IFMT) == _S_IFCHR) {
        return "a character device";
    }
#endif
    return "not a regular file";
}

/* The bytes of the regular file at path (at most FMU_MAX_PROFILE_BYTES), NUL-terminated, through
 * the host's allocator; NULL with road_profile.py's message. Opened without blocking, then judged by
 * fstat of the opened descriptor. */
static char *read_profile_file(const char *path, const sp_allocator *allocator, size_t *size, fmu_text *message)
{
    file_status st;
    char *bytes;
    size_t capacity, length = 0;
    const int fd = open_profile(path);
    if (fd < 0) {
        refuse_unreadable(message, path, errno);
        return NULL;
    }
    if (status_of(fd, &st) != 0) {
        refuse_unreadable(message, path, errno);
        close_file(fd);
        return NULL;
    }
    if (!IS_REGULAR(st.st_mode)) {
        refuse_path(message, "a regular file", path);
        fmu_text_append(message, ", ");
        fmu_text_append(message, file_kind(&st));
        close_file(fd);
        return NULL;
    }
    /* Room for one byte past the limit (a file may be longer than fstat said) and the NUL. */
    capacity = st.st_size >= 0 && (unsigned long long)st.st_size < FMU_MAX_PROFILE_BYTES ? (size_t)st.st_size + 2
                                                                                         : FMU_MAX_PROFILE_BYTES + 2;
    bytes = (char *)sp_allocate_bytes(allocator, capacity);
    while (bytes != NULL && length <= FMU_MAX_PROFILE_BYTES) {
        long got;
        if (length + 1 == capacity) { /* longer than fstat said: grow, up to the limit */
            const size_t larger = 2 * capacity < FMU_MAX_PROFILE_BYTES + 2 ? 2 * capacity : FMU_MAX_PROFILE_BYTES + 2;
            char *grown = (char *)sp_allocate_bytes(allocator, larger);
            if (grown != NULL) {
                memcpy(grown, bytes, length);
            }
            sp_release(allocator, bytes);
            bytes = grown;
            capacity = larger;
            continue;
        }
        got = (long)read_bytes(fd, bytes + length, capacity - 1 - length);
        if (got < 0 && errno == EINTR) {
            continue;
        }
        if (got < 0) {
            refuse_unreadable(message, path, errno);
            sp_release(allocator, bytes);
            close_file(fd);
            return NULL;
        }
        if (got == 0) {
            break;
        }
        length += (size_t)got;
    }
    close_file(fd);
    if (bytes == NULL) {
        fmu_text_clear(message);
        fmu_text_append(message, "out of memory reading the road profile");
        return NULL;
    }
    if (length > FMU_MAX_PROFILE_BYTES) {
        refuse_profile(message, path, " is larger than " FMU_MAX_PROFILE_BYTES_TEXT ", the limit");
        sp_release(allocator, bytes);
        return NULL;
    }
    bytes[length] = '\0';
    *size = length;
    return bytes;
}

/* Read the profile file at path into t (rows of road_profile.py's module docstring); 0, or -1 with its
 * message. */
static int read_profile(const char *path, const sp_allocator *allocator, table *t, fmu_text *message)
{
    size_t size = 0;
    char *bytes = read_profile_file(path, allocator, &size, message);
    char *p, *end;
    long number = 0, rows = 0, listed = 0;
    if (bytes == NULL) {
        return -1;
    }
    p = bytes;
    end = bytes + size;
    if (size >= 3 && memcmp(p, "\xef\xbb\xbf", 3) == 0) {
        p += 3;
    }
    {
        const char *q = p;
        while (q < end) {
            const char *lf = memchr(q, '\n', (size_t)(end - q));
            ++rows;
            q = lf != NULL ? lf + 1 : end;
        }
    }
    if (rows > FMU_MAX_PROFILE_ROWS) {
        refuse_profile(message, path, " has more than " FMU_MAX_PROFILE_ROWS_TEXT " rows, the limit");
        sp_release(allocator, bytes);
        return -1;
    }
    while (p < end) {
        char *lf = memchr(p, '\n', (size_t)(end - p));
        char *stop = lf != NULL ? lf : end, *first = p, *comma = NULL, *q;
        long fields = 1;
        ++number;
        if (stop > p && stop[-1] == '\r') {
            --stop;
        }
        while (first < stop && is_blank(*first)) {
            ++first;
        }
        if (first == stop || *first == '#') {
            p = lf != NULL ? lf + 1 : end;
            continue;
        }
        for (q = p; q < stop; ++q) {
            if (*q == ',') {
                comma = comma != NULL ? comma : q;
                ++fields;
            }
        }
        if (fields == 2 && is_decimal(p, comma) && is_decimal(comma + 1, stop)) {
            const double distance = decimal_value(p, comma), height = decimal_value(comma + 1, stop);
            if (isinf(distance) || isinf(height)) {
                refuse_row(message, path, number);
                fmu_text_append(message, isinf(distance) ? ", field 1" : ", field 2");
                fmu_text_append(message, " is beyond the range of a double: ");
                append_field(message, isinf(distance) ? p : comma + 1, isinf(distance) ? comma : stop);
                sp_release(allocator, bytes);
                return -1;
            }
            if (table_add(t, allocator, distance, height) != 0) {
                fmu_text_clear(message);
                fmu_text_append(message, "out of memory reading the road profile");
                sp_release(allocator, bytes);
                return -1;
            }
        } else if (listed > 0) { /* one header row is allowed, before the data */
            refuse_row(message, path, number);
            if (fields != 2) {
                fmu_text_append(message, ", got ");
                fmu_text_append_integer(message, fields);
                fmu_text_append(message, fields == 1 ? " field" : " fields");
            } else {
                const int second = is_decimal(p, comma);
                fmu_text_append(message, second ? ", field 2" : ", field 1");
                fmu_text_append(message, " is not a decimal number: ");
                append_field(message, second ? comma + 1 : p, second ? stop : comma);
            }
            sp_release(allocator, bytes);
            return -1;
        }
        ++listed;
        p = lf != NULL ? lf + 1 : end;
    }
    sp_release(allocator, bytes);
    return 0;
}

/* MeasuredRoad.__post_init__: at least 2 rows, finite, distances and heights within bounds, distance
 * increasing. */
static int check_profile(const char *path, const table *t, fmu_text *message)
{
    size_t i;
    fmu_text_clear(message);
    if (t->count < 2) {
        profile_where(message, path);
        fmu_text_append(message, " must have at least 2 rows of distance, height; got ");
        fmu_text_append_integer(message, (long)t->count);
        return -1;
    }
    for (i = 0; i < 2 * t->count; ++i) {
        if (!isfinite(t->rows[i])) {
            profile_where(message, path);
            fmu_text_append(message, " must hold finite numbers only");
            return -1;
        }
    }
    for (i = 0; i < t->count; ++i) {
        if (fabs(t->rows[2 * i]) > FMU_MAX_ROAD_DISTANCE) {
            profile_where(message, path);
            fmu_text_append(message, ": distances must lie within +-" FMU_MAX_ROAD_DISTANCE_TEXT " m, data row ");
            fmu_text_append_integer(message, (long)i + 1);
            fmu_text_append(message, " has ");
            fmu_text_append_real(message, t->rows[2 * i]);
            fmu_text_append(message, " m");
            return -1;
        }
    }
    for (i = 0; i < t->count; ++i) {
        if (fabs(t->rows[2 * i + 1]) > FMU_MAX_ROAD_HEIGHT) {
            profile_where(message, path);
            fmu_text_append(message, ": heights must lie within +-" FMU_MAX_ROAD_HEIGHT_TEXT " m, data row ");
            fmu_text_append_integer(message, (long)i + 1);
            fmu_text_append(message, " has ");
            fmu_text_append_real(message, t->rows[2 * i + 1]);
            fmu_text_append(message, " m");
            return -1;
        }
    }
    for (i = 1; i < t->count; ++i) {
        if (!(t->rows[2 * i] > t->rows[2 * i - 2])) {
            profile_where(message, path);
            fmu_text_append(message, ": distance must increase strictly, row ");
            fmu_text_append_integer(message, (long)i + 1);
            fmu_text_append(message, " has ");
            fmu_text_append_real(message, t->rows[2 * i]);
            fmu_text_append(message, " after ");
            fmu_text_append_real(message, t->rows[2 * i - 2]);
            return -1;
        }
    }
    return 0;
}

static int is_absolute(const char *path)
{
    return path[0] == '/' || path[0] == '\\' ||
           (((path[0] >= 'A' && path[0] <= 'Z') || (path[0] >= 'a' && path[0] <= 'z')) && path[1] == ':');
}

static fmu_model_status create(const sp_allocator *allocator, const fmu_value *v, const char *resource_dir,
                               void **model, fmu_text *message)
{
    sp_road_profile profile;
    sp_error error = {SP_OK, NULL, 0.0};
    road_model *m;
    table t = {NULL, 0, 0};
    double *distance = NULL;
    long Np = 0;
    const double ts = v[VR_CONTROLLER_SAMPLE_TIME].real;
    const char *kind = v[VR_ROAD_PROFILE].string;
    sp_status status;
    fmu_steps_of("controller.preview", v[VR_CONTROLLER_PREVIEW].real, ts, &Np, message);
    memset(&profile, 0, sizeof profile);
    profile.speed = v[VR_ROAD_SPEED].real;
    m = (road_model *)sp_allocate_bytes(allocator, sizeof *m);
    if (m == NULL) {
        fmu_text_append(message, "out of memory");
        return FMU_MODEL_FAILED;
    }
    if (strcmp(kind, "random") == 0) {
        profile.kind = SP_ROAD_RANDOM;
        profile.seed = (uint64_t)v[VR_ROAD_SEED].integer;
        profile.roughness = v[VR_ROAD_ROUGHNESS].real;
        if (profile.roughness == 0.0 &&  /* unset: the class value */
            sp_roughness_of_class(v[VR_ROAD_ISO_CLASS].string[0], &profile.roughness, &error) != SP_OK) {
            goto core_failure;
        }
    } else if (strcmp(kind, "bump") == 0) {
        profile.kind = SP_ROAD_BUMP;
        profile.bump_height = v[VR_ROAD_BUMP_HEIGHT].real;
        profile.bump_length = v[VR_ROAD_BUMP_LENGTH].real;
        profile.bump_start = v[VR_ROAD_BUMP_START].real;
    } else {
        const char *path = v[VR_ROAD_PATH].string;
        size_t i;
        int written;
        if (is_absolute(path) || resource_dir == NULL) {
            written = snprintf(m->path, sizeof m->path, "%s", path);
        } else {
            const size_t length = strlen(resource_dir);
            const int slash = length > 0 && (resource_dir[length - 1] == '/' || resource_dir[length - 1] == '\\');
            written = snprintf(m->path, sizeof m->path, "%s%s%s", resource_dir, slash ? "" : "/", path);
        }
        if (written < 0 || (size_t)written >= sizeof m->path) {
            fmu_text_clear(message);
            fmu_text_append(message, "road.path is too long, got ");
            fmu_text_append_string_repr(message, path);
            sp_release(allocator, m);
            return FMU_MODEL_FAILED;
        }
        if (read_profile(m->path, allocator, &t, message) != 0 || check_profile(m->path, &t, message) != 0) {
            sp_release(allocator, t.rows);
            sp_release(allocator, m);
            return FMU_MODEL_FAILED;
        }
        distance = sp_allocate_doubles(allocator, 2 * t.count);
        if (distance == NULL) {
            sp_release(allocator, t.rows);
            sp_release(allocator, m);
            fmu_text_append(message, "out of memory");
            return FMU_MODEL_FAILED;
        }
        for (i = 0; i < t.count; ++i) {
            distance[i] = t.rows[2 * i];
            distance[t.count + i] = t.rows[2 * i + 1];
        }
        sp_release(allocator, t.rows);
        profile.kind = SP_ROAD_MEASURED;
        profile.count = t.count;
        profile.distance = distance;
        profile.height = distance + t.count;
    }
    status = sp_road_with_lookahead_create(&m->road, &profile, ts, (int)Np, v[VR_NOISE_PREVIEW].real,
                                           (uint64_t)v[VR_NOISE_SEED].integer, allocator, &error);
    sp_release(allocator, distance);  /* the road keeps its own copy */
    if (status == SP_ERROR_PROFILE_END) {
        fmu_text_clear(message);
        fmu_text_append(message, "road profile ");
        fmu_text_append(message, m->path);
        fmu_text_append(message, " is too short for the look-ahead of controller.preview = ");
        fmu_text_append_real(message, v[VR_CONTROLLER_PREVIEW].real);
        fmu_text_append(message, " s");
        sp_release(allocator, m);
        return FMU_MODEL_FAILED;
    }
    if (status != SP_OK) {
        goto core_failure;
    }
    *model = m;
    return FMU_MODEL_OK;

core_failure:
    fmu_text_clear(message);
    fmu_append_core_error(message, &error);
    sp_release(allocator, m);
    return FMU_MODEL_FAILED;
}

static void outputs(void *model, fmu_value *v)
{
    const road_model *m = (const road_model *)model;
    sp_road_outputs o;
    /* The step before checked that the readings of this k exist, so this cannot fail. */
    if (sp_road_with_lookahead_outputs(&m->road, &o) == SP_OK) {
        v[VR_ROAD_HEIGHT].real = o.road_height;
        v[VR_ROAD_RATE].real = o.road_rate;
        v[VR_PREVIEW_MEASUREMENT].real = o.preview_measurement;
    }
}

static fmu_model_status step(void *model, const fmu_value *v, fmu_text *message)
{
    road_model *m = (road_model *)model;
    const sp_road_profile *p = &m->road.profile;
    (void)v;
    if (sp_road_with_lookahead_step(&m->road) == SP_OK) {
        return FMU_MODEL_OK;
    }
    fmu_text_clear(message);
    fmu_text_append(message, "road profile ");
    fmu_text_append(message, m->path);
    fmu_text_append(message, " ends at ");
    fmu_text_append_real(message, p->distance[p->count - 1]);
    fmu_text_append(message, " m, the run needs more at ");
    fmu_text_append_real(message, p->speed);
    fmu_text_append(message, " m/s (t=");
    fmu_text_append_real(message, (double)(m->road.step_count + 1) * m->road.sample_time);
    fmu_text_append(message, " s, with the look-ahead)");
    return FMU_MODEL_FAILED;
}

/* The evolving state: this record; for a random profile then a random_road_state and the rate
 * ring (preview_steps + 1 doubles, w1(k) at head). */
typedef struct road_state {
    int64_t step_count;        /* the FMU's count of completed steps */
    double eta;
    fmu_generator_state rng;   /* look-ahead noise */
} road_state;

typedef struct random_road_state {
    fmu_generator_state road_rng;
    int64_t head;              /* 0..preview_steps */
    double height;
} random_road_state;

static size_t ring_size(const sp_road_with_lookahead *r)
{
    return r->profile.kind == SP_ROAD_RANDOM ? (size_t)r->preview_steps + 1 : 0;
}

static size_t state_size(const void *model)
{
    const sp_road_with_lookahead *r = &((const road_model *)model)->road;
    const size_t ring = ring_size(r);
    return sizeof(road_state) + (ring ? sizeof(random_road_state) + ring * sizeof(double) : 0);
}

static void save_state(const void *model, unsigned char *blob)
{
    const sp_road_with_lookahead *r = &((const road_model *)model)->road;
    const size_t ring = ring_size(r);
    road_state s;
    memset(&s, 0, sizeof s);
    s.step_count = r->step_count;
    s.eta = r->eta;
    fmu_save_generator(&r->rng, &s.rng);
    memcpy(blob, &s, sizeof s);
    if (ring) {
        random_road_state t;
        memset(&t, 0, sizeof t);
        fmu_save_generator(&r->road_rng, &t.road_rng);
        t.head = (int64_t)r->head;
        t.height = r->height;
        memcpy(blob + sizeof s, &t, sizeof t);
        memcpy(blob + sizeof s + sizeof t, r->rates, ring * sizeof(double));
    }
}

static int check_state(const void *model, const unsigned char *blob, long steps, fmu_text *message)
{
    const road_model *m = (const road_model *)model;
    const sp_road_with_lookahead *r = &m->road;
    road_state s;
    memcpy(&s, blob, sizeof s);
    if (fmu_check_range(message, "road state", "step_count", s.step_count, steps, steps,
                        " (the FMU's count of completed steps)") != 0 ||
        fmu_check_generator(message, "road state", "the look-ahead generator", &s.rng, SP_PREVIEW_STREAM,
                            (uint64_t)s.step_count + 1u) != 0) {
        return -1;
    }
    if (ring_size(r)) {
        random_road_state t;
        memcpy(&t, blob + sizeof s, sizeof t);
        return fmu_check_range(message, "road state", "head", t.head, 0, r->preview_steps,
                               " (the rate ring of controller.preview)") != 0 ||
                       fmu_check_generator(message, "road state", "the road generator", &t.road_rng, SP_ROAD_STREAM,
                                           (uint64_t)s.step_count + (uint64_t)r->preview_steps + 1u) != 0
                   ? -1
                   : 0;
    }
    if (r->profile.kind == SP_ROAD_MEASURED) {
        sp_road_with_lookahead at = *r;  /* the readings of step_count must be on the profile */
        sp_road_outputs o;
        at.step_count = (long)s.step_count;
        if (sp_road_with_lookahead_outputs(&at, &o) != SP_OK) {
            fmu_text_append(message, "road state: step_count ");
            fmu_text_append_integer(message, (long)s.step_count);
            fmu_text_append(message, " is past the end of road profile ");
            fmu_text_append(message, m->path);
            return -1;
        }
    }
    return 0;
}

static void restore_state(void *model, const unsigned char *blob)
{
    sp_road_with_lookahead *r = &((road_model *)model)->road;
    const size_t ring = ring_size(r);
    road_state s;
    memcpy(&s, blob, sizeof s);
    r->step_count = (long)s.step_count;
    r->eta = s.eta;
    fmu_load_generator(&r->rng, &s.rng);
    if (ring) {
        random_road_state t;
        memcpy(&t, blob + sizeof s, sizeof t);
        fmu_load_generator(&r->road_rng, &t.road_rng);
        r->head = (size_t)t.head;
        r->height = t.height;
        memcpy(r->rates, blob + sizeof s + sizeof t, ring * sizeof(double));
    }
}

const fmu_model fmu_road_model = {create, destroy, outputs, step, state_size, save_state, check_state,
                                  restore_state};
