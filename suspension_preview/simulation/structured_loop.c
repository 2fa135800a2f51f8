/* The batched simulator's structured closed loop in C (structured_loop.py; the numpy loop is
 * structured_simulation.py, whose step this is).
 *
 * Runs are stepped LANES at a time, each group through all its steps (its state stays in the L1
 * cache); before them the group's look-ahead readings and road rows are written (known_rows), after
 * them its forces (the commands, lt steps later: force_rows). The group's state is the estimates'
 * window (n + SLACK rows of LANES values: xh(k) is rows head .. head + n - 1, moved on by one per step,
 * which shifts both chains, and back to the start when head reaches SLACK), the commands' ring (lt rows:
 * u(j) in row j % lt) and z's first rows. A step is
 *
 *   z = [x; f; w1(k); sensor noise (2); yw(k); u(k); the columns of xh that Q reads] (the samples
 *   read from each run's rows, as the draws hold them),
 *   Q z (each row summed over Q's nonzero entries in column order, one product and one sum at a time),
 *   the logged values (a row of LANES values per signal into a tile of TILE steps, then 4 x 4 blocks
 *   transposed into each run's rows),
 *   the plausibility of the readings (|reading| <= limit; NaN fails), for the group at once and run by
 *   run only when one fails: a run with a dropout gets the rows of its pattern of channels (that
 *   pattern's matrix times z, summed over every column),
 *   the window moved on and Q z's predictor rows written into it, then a dropout's rows over them,
 *   u(k) into the ring, u(k+1) = sum_i (-Kc)_i xh(k+1)_i (in i order), x = Q z's first four rows.
 *
 * Compiled with -ffp-contract=off (no fused multiply-add): a lane's value does not depend on the
 * vector width or the instruction set.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#define LANES 16 /* as ADD_SCALED and STORE assume; the group's window, (n + SLACK) x LANES values, in L1 */
/* Steps between two moves of the window back to the buffer's start: the buffer stays small (n + SLACK
 * rows, in the L1 cache up to n ~ 200), the move costs n rows every SLACK steps. */
#define SLACK 16
/* Steps of the logged values kept in a group's tile (one cache line of each signal of each run) before
 * they are written into the runs' rows, with stores that bypass the cache where a line is whole (a
 * multiple of 4: flush's blocks). */
#define TILE 8
/* Rows of z (as _FORCE .. _ESTIMATE of structured_simulation.py). */
enum { FORCE = 4, RATE = 5, NOISE = 6, PREVIEW = 8, COMMAND = 9, ESTIMATE = 10 };
/* Rows of Q z: the body acceleration, then the readings. */
enum { ACCELERATION = 4, READINGS = 5 };
/* Logged signals, in the order of structured_loop.LOGGED. */
enum { LOG_COMMAND, LOG_TRAVEL, LOG_TIRE, LOG_ACCELERATION, LOG_MEASURED_TRAVEL, LOG_MEASURED_ACCELERATION,
       LOG_FORCE, LOG_PREVIEW, LOG_ROAD_RATE, LOG_ROAD_HEIGHT, LOGGED, STEPPED = LOG_FORCE };

struct sp_loop {
    int64_t runs, steps, n, m, lt, preview_steps;
    int64_t width, height, predictor;   /* Q is height x width; its predictor rows start at predictor */
    const int64_t *entries_start;       /* Q's row j: entries entries_start[j] .. entries_start[j + 1] - 1 */
    const int64_t *entries_column;      /* of Q's nonzero entries, row by row, columns ascending */
    const double *entries_value;
    int64_t estimated;                  /* z[ESTIMATE + j] = xh[columns[j]] */
    const int64_t *columns;
    int64_t rows_count;                 /* Q z's row predictor + j is xh(k+1)[rows[j]] */
    const int64_t *rows;
    const double *minus_Kc;             /* n */
    const double *limits;               /* m */
    /* Pattern p (bit i: channel i arrived): rows dropout_rows[start[p] .. start[p + 1]) of xh(k+1),
     * their matrix dropout_Q (one row of width each); p = 2^m - 1 has none. */
    const int64_t *dropout_start;
    const int64_t *dropout_rows;
    const double *dropout_Q;
    const double *rates;                /* (runs, rate_steps), m/s */
    int64_t rate_steps;                 /* >= steps + preview_steps */
    const double *sensors;              /* (runs, noise_steps, 2), m and m/s^2 */
    const double *preview_noise;        /* (runs, noise_steps), m/s */
    int64_t noise_steps;
    const double *heights;              /* (runs, height_steps), m */
    int64_t height_steps;
    double *const *logged;              /* LOGGED arrays (runs, steps), each starting on a cache line */
};

/* Four lanes' values (GCC's vector extension: one AVX2 register, or two SSE2 ones); a group's row is
 * LANES / 4 of them, summed into eight variables, which stay in registers. */
typedef double quad_t __attribute__((vector_size(4 * sizeof(double))));

#define ZERO quad_t acc0 = {0.0, 0.0, 0.0, 0.0}, acc1 = acc0, acc2 = acc0, acc3 = acc0
#define EACH(op) op(0) op(1) op(2) op(3)
#define ADD_QUAD(i) { quad_t v; memcpy(&v, at + 4 * (i), sizeof v); acc##i += g * v; }
#define STORE_QUAD(i) memcpy(to + 4 * (i), &acc##i, sizeof acc##i);
/* acc0 .. acc7 += the scalar times the LANES values at values. */
#define ADD_SCALED(scalar, values) \
    do { const double g = (scalar); const double *at = (values); EACH(ADD_QUAD) } while (0)
/* The LANES values at values = acc0 .. acc7. */
#define STORE(values) do { double *to = (values); EACH(STORE_QUAD) } while (0)

/* The step loop is compiled twice on x86-64 Linux, for AVX2 and for any x86-64, and the first is taken
 * where the processor has AVX2 (the same numbers either way: every lane's operations are the same). */
#if defined(__x86_64__) && defined(__linux__)
#define FOR_EACH_MACHINE __attribute__((target_clones("avx2", "default")))
#else
#define FOR_EACH_MACHINE
#endif

/* 4 x 4 values: row j of the result is column j of rows r0 .. r3 (moves only, no arithmetic). */
typedef int64_t index_t __attribute__((vector_size(4 * sizeof(int64_t))));
#if defined(__clang__)
#define SHUFFLE(a, b, i, j, k, l) __builtin_shufflevector(a, b, i, j, k, l)
#else
#define SHUFFLE(a, b, i, j, k, l) __builtin_shuffle(a, b, (index_t){i, j, k, l})
#endif
static inline void transpose(quad_t *r)
{
    const quad_t t0 = SHUFFLE(r[0], r[1], 0, 4, 2, 6), t1 = SHUFFLE(r[0], r[1], 1, 5, 3, 7),
                 t2 = SHUFFLE(r[2], r[3], 0, 4, 2, 6), t3 = SHUFFLE(r[2], r[3], 1, 5, 3, 7);
    r[0] = SHUFFLE(t0, t2, 0, 1, 4, 5);
    r[1] = SHUFFLE(t1, t3, 0, 1, 4, 5);
    r[2] = SHUFFLE(t0, t2, 2, 3, 6, 7);
    r[3] = SHUFFLE(t1, t3, 2, 3, 6, 7);
}

/* The tile's count steps from step start (a row of LANES values per signal and step) into the rows of
 * the group's runs, four runs by four steps at a time. */
FOR_EACH_MACHINE static void flush(const struct sp_loop *s, int64_t first, int64_t lanes, int64_t start, int64_t count,
                  const double *tile)
{
    for (int64_t i = 0; i < STEPPED; i++)
        for (int64_t q = 0; q < lanes; q += 4) {
            quad_t lines[4][TILE / 4];  /* four runs' TILE steps */
            for (int h = 0; h < TILE / 4; h++) {
                quad_t r[4];
                for (int j = 0; j < 4; j++)
                    memcpy(&r[j], tile + ((i * TILE) + 4 * h + j) * LANES + q, sizeof r[j]);
                transpose(r);
                for (int j = 0; j < 4; j++)
                    lines[j][h] = r[j];
            }
            for (int64_t j = 0; j < 4 && q + j < lanes; j++) {
                double *to = s->logged[i] + (first + q + j) * s->steps + start;
                const double *from = (const double *)lines[j];
#if defined(__SSE2__)
                if (count == TILE && (uintptr_t)to % 64 == 0) {
                    for (int t = 0; t < TILE; t += 2)
                        _mm_stream_pd(to + t, _mm_loadu_pd(from + t));
                    continue;
                }
#endif
                memcpy(to, from, (size_t)count * sizeof *to);
            }
        }
}

/* The rows of the group's runs that do not need the loop: the look-ahead readings (the road's rate
 * preview_steps later plus the sensor's noise), the road's rate and height. */
static void known_rows(const struct sp_loop *s, int64_t first, int64_t lanes)
{
    const size_t bytes = (size_t)s->steps * sizeof(double);
    for (int64_t l = 0; l < lanes; l++) {
        const int64_t run = first + l;
        const double *rate = s->rates + run * s->rate_steps, *noise = s->preview_noise + run * s->noise_steps;
        double *preview = s->logged[LOG_PREVIEW] + run * s->steps;
        for (int64_t k = 0; k < s->steps; k++)
            preview[k] = rate[s->preview_steps + k] + noise[k];
        memcpy(s->logged[LOG_ROAD_RATE] + run * s->steps, rate, bytes);
        memcpy(s->logged[LOG_ROAD_HEIGHT] + run * s->steps, s->heights + run * s->height_steps, bytes);
    }
}

/* The forces of the group's runs: the commands, lt steps later (none before). */
static void force_rows(const struct sp_loop *s, int64_t first, int64_t lanes)
{
    const int64_t steps = s->steps, lt = s->lt < steps ? s->lt : steps;
    for (int64_t l = 0; l < lanes; l++) {
        double *force = s->logged[LOG_FORCE] + (first + l) * steps;
        memset(force, 0, (size_t)lt * sizeof *force);
        memcpy(force + lt, s->logged[LOG_COMMAND] + (first + l) * steps, (size_t)(steps - lt) * sizeof *force);
    }
}

/* Whether every lane's m readings (rows of LANES values from readings) are within +-limits (NaN is not). */
static int plausible(const double *readings, int64_t m, const double *limits)
{
    typedef int64_t mask_t __attribute__((vector_size(4 * sizeof(int64_t))));
    mask_t every = {-1, -1, -1, -1};
    for (int64_t i = 0; i < m; i++)
        for (int q = 0; q < LANES; q += 4) {
            quad_t v;
            memcpy(&v, readings + i * LANES + q, sizeof v);
            every &= (v <= limits[i]) & (-v <= limits[i]);  /* |v| <= limit, false for NaN */
        }
    return (every[0] & every[1] & every[2] & every[3]) != 0;
}

FOR_EACH_MACHINE static void group(const struct sp_loop *s, int64_t first, int64_t lanes, double *buffer,
                                   double *ring, double *head_rows, const double **z, double *out, double *late,
                                   int64_t *pattern, double *tile)
{
    const int64_t n = s->n, m = s->m, lt = s->lt, steps = s->steps;
    const int64_t everything = ((int64_t)1 << m) - 1, room = s->dropout_start[everything];
    const size_t row = LANES * sizeof(double);
    double *preview = head_rows + PREVIEW * LANES;
    int64_t head = 0;
    memset(buffer, 0, (size_t)(n + SLACK) * row);
    memset(ring, 0, (size_t)(lt ? lt : 1) * row);
    memset(head_rows, 0, ESTIMATE * row);
    known_rows(s, first, lanes);
    for (int64_t k = 0; k < steps; k++) {
        if (head == SLACK) {
            memmove(buffer, buffer + head * LANES, (size_t)n * row);
            head = 0;
        }
        memcpy(head_rows + FORCE * LANES, lt ? ring + (k % lt) * LANES : head_rows + COMMAND * LANES, row);
        for (int64_t l = 0; l < lanes; l++) {  /* step k of each run's rows (the lanes past the last run 0) */
            const double *noise = s->sensors + ((first + l) * s->noise_steps + k) * 2;
            head_rows[RATE * LANES + l] = s->rates[(first + l) * s->rate_steps + k];
            head_rows[NOISE * LANES + l] = noise[0];
            head_rows[(NOISE + 1) * LANES + l] = noise[1];
            preview[l] = s->logged[LOG_PREVIEW][(first + l) * steps + k];  /* known_rows' */
        }
        for (int64_t j = 0; j < s->estimated; j++)
            z[ESTIMATE + j] = buffer + (head + s->columns[j]) * LANES;
        for (int64_t j = 0; j < s->height; j++) {
            ZERO;
            for (int64_t e = s->entries_start[j]; e < s->entries_start[j + 1]; e++)
                ADD_SCALED(s->entries_value[e], z[s->entries_column[e]]);
            STORE(out + j * LANES);
        }

        double *at = tile + (k % TILE) * LANES;  /* the stepped signals' rows of step k */
        memcpy(at + LOG_COMMAND * TILE * LANES, head_rows + COMMAND * LANES, row);
        memcpy(at + LOG_TRAVEL * TILE * LANES, head_rows, row);
        memcpy(at + LOG_TIRE * TILE * LANES, head_rows + LANES, row);
        memcpy(at + LOG_ACCELERATION * TILE * LANES, out + ACCELERATION * LANES, row);
        memcpy(at + LOG_MEASURED_TRAVEL * TILE * LANES, out + READINGS * LANES, row);
        memcpy(at + LOG_MEASURED_ACCELERATION * TILE * LANES, out + (READINGS + 1) * LANES, row);
        if (k % TILE == TILE - 1 || k == steps - 1)
            flush(s, first, lanes, k - k % TILE, k % TILE + 1, tile);

        const int checked = !plausible(out + READINGS * LANES, m, s->limits);  /* then run by run */
        int dropouts = 0;
        for (int64_t l = 0; checked && l < lanes; l++) {
            int64_t p = 0;
            for (int64_t i = 0; i < m; i++)
                if (fabs(out[(READINGS + i) * LANES + l]) <= s->limits[i])
                    p |= (int64_t)1 << i;
            pattern[l] = p;
            if (p == everything)
                continue;
            dropouts = 1;
            for (int64_t j = s->dropout_start[p]; j < s->dropout_start[p + 1]; j++) {  /* before z's rows move */
                const double *a = s->dropout_Q + j * s->width;
                double acc = 0.0;
                for (int64_t c = 0; c < s->width; c++)
                    acc += a[c] * z[c][l];
                late[l * room + (j - s->dropout_start[p])] = acc;
            }
        }
        head += 1;  /* both chains shift */
        for (int64_t j = 0; j < s->rows_count; j++)
            memcpy(buffer + (head + s->rows[j]) * LANES, out + (s->predictor + j) * LANES, row);
        for (int64_t l = 0; dropouts && l < lanes; l++) {
            const int64_t p = pattern[l];
            for (int64_t j = s->dropout_start[p]; j < s->dropout_start[p + 1]; j++)
                buffer[(head + s->dropout_rows[j]) * LANES + l] = late[l * room + (j - s->dropout_start[p])];
        }
        if (lt)
            memcpy(ring + (k % lt) * LANES, head_rows + COMMAND * LANES, row);
        ZERO;  /* u(k+1) */
        for (int64_t i = 0; i < n; i++)
            ADD_SCALED(s->minus_Kc[i], buffer + (head + i) * LANES);
        STORE(head_rows + COMMAND * LANES);
        memcpy(head_rows, out, 4 * row);
    }
#if defined(__SSE2__)
    _mm_sfence();  /* the streamed commands done before force_rows reads them */
#endif
    force_rows(s, first, lanes);
}

/* Steps every run; returns 0, or 1 when memory for a group's state cannot be had. */
int sp_structured_run(const struct sp_loop *s)
{
    const int64_t room = s->dropout_start[((int64_t)1 << s->m) - 1];
    double *buffer = malloc((size_t)(s->n + SLACK) * LANES * sizeof(double));
    double *ring = malloc((size_t)(s->lt ? s->lt : 1) * LANES * sizeof(double));
    double *head_rows = malloc(ESTIMATE * LANES * sizeof(double));
    double *out = malloc((size_t)s->height * LANES * sizeof(double));
    double *late = malloc((size_t)(room ? room : 1) * LANES * sizeof(double));
    const double **z = malloc((size_t)s->width * sizeof *z);
    double *tile = calloc(STEPPED * LANES * TILE, sizeof(double));  /* a last tile's unused rows too */
    int64_t pattern[LANES];
    int status = 1;
    if (buffer && ring && head_rows && out && late && z && tile) {
        for (int64_t c = 0; c < ESTIMATE; c++)
            z[c] = head_rows + c * LANES;
        for (int64_t first = 0; first < s->runs; first += LANES) {
            const int64_t lanes = s->runs - first < LANES ? s->runs - first : LANES;
            group(s, first, lanes, buffer, ring, head_rows, z, out, late, pattern, tile);
        }
#if defined(__SSE2__)
        _mm_sfence();  /* the streamed stores done before the caller reads the rows */
#endif
        status = 0;
    }
    free(buffer);
    free(ring);
    free(head_rows);
    free(out);
    free(late);
    free(z);
    free(tile);
    return status;
}
