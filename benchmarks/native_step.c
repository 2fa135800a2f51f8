/* Timing of native FMUs in a C host (benchmarks/native.py compiles and runs it).
 *
 * usage: native_step BINARY GUID TS_VR DELAY_VR PREVIEW_VR INPUT_VR0 INPUT_VR1 INPUT_VR2 COMMAND_VR N
 *                    SAMPLE_TIME DELAY PREVIEW L NP INITS
 * (controller.sample_time, .delay, .preview in s; L and NP the delay and preview in samples)
 * Prints, in seconds:
 *   init T         fmi2ExitInitializationMode at those settings (the whole design), best of INITS
 *                  instances (each instantiated, initialized and freed but the last)
 *   step T         best of 35 blocks of 2,000 steps, per step: set 3 inputs, fmi2DoStep, get the command
 *   bare T         the same blocks of a bare loop: y = W z with W of (n + 1) x (n + 3) (the dense
 *                  step's W, n = 4 + L + NP + 1), four rows at a time as the core's sp_gemv, z swapped
 *                  with y each step, as the dense one-matrix step does
 *   rings T        the same blocks of a bare loop of the structured step's operations: the car's
 *                  4 x 4 update with the innovation of 3 channels through 5 gain rows, one value
 *                  written into each of two mirrored rings (L and NP + 1 long) whose heads move, and
 *                  the next command as the dot product of the gain over the 4 states and both windows
 *   worst T        the slowest single step of N steps (clock_gettime around each)
 *
 * usage: native_step loop PLAN STEPS BLOCKS STEP_SIZE
 * The bare loop of a co-simulation: loads, instantiates and initializes the FMUs of PLAN, then makes
 * the plan's calls for BLOCKS blocks of STEPS macro steps, as the master's plan does: at step k
 * (t = k STEP_SIZE) the exchange (none at k = 0: it is made once in initialization mode), the row
 * copied into a buffer, every FMU's fmi2DoStep. PLAN has one item a line:
 *   fmu BINARY GUID RESOURCE_URI    an FMU (numbered from 0 in the order given, stepped in that order)
 *   param FMU R|I|B|S VR VALUE      a start value, set in initialization mode (S: the rest of the line)
 *   get FMU N VR...                 one fmi2GetReal of N values, into the next N value slots
 *   set FMU N VR... SLOT...         one fmi2SetReal of N values, from these slots
 *   log SLOT...                     the row's columns
 * Prints "loop T" (s per macro step, the best block) and "row V..." (%.17g, the row of step STEPS - 1).
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)category;
    fprintf(stderr, "%s %d %s\n", name, (int)status, message);
}

#define BLOCK 2000
#define BLOCKS 35

/* The structured step's operations on random data (sp_controller.c's structured_step, bare). */
typedef struct rings {
    long l, p;
    double F[16], G[4], H[4], ca[4], K[5 * 3], Kx[4], *Ku, *Kw, x[4], *c, *w, u;
    long ch, wh;
} rings;

static double rings_step(rings *r, const double *y)
{
    const double *c = r->c + r->ch, *w = r->w + r->wh;
    const double applied = r->l ? c[0] : r->u;
    double e[3], xn[4], newest, command;
    long i, j;
    e[0] = y[0] - r->x[0];
    e[1] = y[1] - (r->ca[0] * r->x[0] + r->ca[1] * r->x[1] + r->ca[2] * r->x[2] + r->ca[3] * r->x[3] +
                   applied * 0.004);
    e[2] = y[2] - w[r->p - 1];
    for (i = 0; i < 4; ++i) {
        xn[i] = r->F[i * 4] * r->x[0] + r->F[i * 4 + 1] * r->x[1] + r->F[i * 4 + 2] * r->x[2] +
                r->F[i * 4 + 3] * r->x[3] + applied * r->G[i] + w[0] * r->H[i] +
                r->K[i * 3] * e[0] + r->K[i * 3 + 1] * e[1] + r->K[i * 3 + 2] * e[2];
    }
    newest = w[r->p - 1] + r->K[12] * e[0] + r->K[13] * e[1] + r->K[14] * e[2];
    command = r->Kx[0] * xn[0] + r->Kx[1] * xn[1] + r->Kx[2] * xn[2] + r->Kx[3] * xn[3];
    if (r->l) {
        double sum = 0.0;
        for (j = 0; j + 1 < r->l; ++j) {
            sum += r->Ku[j] * c[j + 1];
        }
        command += sum + r->Ku[r->l - 1] * r->u;
    }
    if (r->p >= 2) {
        double sum = 0.0;
        for (j = 0; j + 2 < r->p; ++j) {
            sum += r->Kw[j] * w[j + 1];
        }
        command += sum + r->Kw[r->p - 2] * newest;
    }
    command = -command;
    memcpy(r->x, xn, sizeof xn);
    if (r->l) {
        r->c[r->ch] = r->u;
        r->c[r->ch + r->l] = r->u;
        r->ch = r->ch + 1 == r->l ? 0 : r->ch + 1;
    }
    {
        const long head = r->wh, at = head == 0 ? r->p - 1 : head - 1;
        r->w[head] = 0.0;
        r->w[head + r->p] = 0.0;
        r->wh = head + 1 == r->p ? 0 : head + 1;
        if (r->p >= 2) {
            r->w[at] = newest;
            r->w[at + r->p] = newest;
        }
    }
    r->u = command;
    return command;
}

static double uniform(double scale)
{
    return ((double)rand() / RAND_MAX - 0.5) * scale;
}

static int controller_main(int argc, char **argv)
{
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c = NULL;
    fmi2ValueReference ts_vr, delay_vr, preview_vr, inputs[3], command_vr;
    long n, rows, cols, k, b, i, j;
    double t0, init, best_step = 1e30, best_bare = 1e30, best_rings = 1e30, worst = 0.0, sink = 0.0;
    double *W, *z, *y, *input_rows;
    fmi2Real ts, delay, preview;
    rings r;
    long init_repeat;
    if (argc != 17) {
        fprintf(stderr, "usage: see the comment at the top\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 3;
    }
    *(void **)&instantiate = dlsym(lib, "fmi2Instantiate");
    *(void **)&setup = dlsym(lib, "fmi2SetupExperiment");
    *(void **)&enter = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)&exit_init = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)&set_real = dlsym(lib, "fmi2SetReal");
    *(void **)&get_real = dlsym(lib, "fmi2GetReal");
    *(void **)&do_step = dlsym(lib, "fmi2DoStep");
    *(void **)&free_instance = dlsym(lib, "fmi2FreeInstance");
    ts_vr = (fmi2ValueReference)atol(argv[3]);
    delay_vr = (fmi2ValueReference)atol(argv[4]);
    preview_vr = (fmi2ValueReference)atol(argv[5]);
    for (i = 0; i < 3; ++i) {
        inputs[i] = (fmi2ValueReference)atol(argv[6 + i]);
    }
    command_vr = (fmi2ValueReference)atol(argv[9]);
    n = atol(argv[10]);
    ts = atof(argv[11]);
    delay = atof(argv[12]);
    preview = atof(argv[13]);
    r.l = atol(argv[14]);
    r.p = atol(argv[15]) + 1;
    init_repeat = atol(argv[16]) > 0 ? atol(argv[16]) : 1;
    rows = 4 + r.l + r.p + 1;
    cols = rows + 2;

    init = 1e30;
    for (i = 0; i < init_repeat; ++i) {  /* the instance of the last one steps */
        double elapsed;
        c = instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        if (c == NULL) {
            return 4;
        }
        setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        set_real(c, &ts_vr, 1, &ts);
        enter(c);
        set_real(c, &delay_vr, 1, &delay);
        set_real(c, &preview_vr, 1, &preview);
        t0 = now();
        if (exit_init(c) != fmi2OK) {
            return 5;
        }
        elapsed = now() - t0;
        init = elapsed < init ? elapsed : init;
        if (i + 1 < init_repeat) {
            free_instance(c);
        }
    }

    input_rows = malloc(sizeof(double) * 3 * BLOCK);
    srand(1);
    for (i = 0; i < 3 * BLOCK; ++i) {
        input_rows[i] = ((double)rand() / RAND_MAX - 0.5) * (i % 3 == 0 ? 0.02 : (i % 3 == 1 ? 2.0 : 0.6));
    }
    W = malloc(sizeof(double) * (size_t)(rows * cols));
    z = calloc((size_t)cols, sizeof(double));
    y = calloc((size_t)cols, sizeof(double));
    for (i = 0; i < rows * cols; ++i) {
        W[i] = uniform(0.01);
    }
    r.Ku = malloc(sizeof(double) * (size_t)(r.l + 1));
    r.Kw = malloc(sizeof(double) * (size_t)r.p);
    r.c = calloc((size_t)(2 * r.l + 1), sizeof(double));
    r.w = calloc((size_t)(2 * r.p), sizeof(double));
    for (i = 0; i < 16; ++i) {
        r.F[i] = uniform(0.5);  /* a contraction, so that the loop stays finite */
    }
    for (i = 0; i < 4; ++i) {
        r.G[i] = uniform(1e-4);
        r.H[i] = uniform(0.01);
        r.ca[i] = uniform(10.0);
        r.Kx[i] = uniform(100.0);
        r.x[i] = 0.0;
    }
    for (i = 0; i < 15; ++i) {
        r.K[i] = uniform(0.1);
    }
    for (i = 0; i < r.l; ++i) {
        r.Ku[i] = uniform(1e-3);
    }
    for (i = 0; i < r.p; ++i) {
        r.Kw[i] = uniform(10.0);
    }
    r.u = 0.0;
    r.ch = 0;
    r.wh = 0;
    for (b = 0; b < BLOCKS; ++b) {
        double start = now(), elapsed;
        for (k = 0; k < BLOCK; ++k) {
            fmi2Real u;
            set_real(c, inputs, 3, input_rows + 3 * k);
            do_step(c, (double)(b * BLOCK + k) * ts, ts, fmi2True);
            get_real(c, &command_vr, 1, &u);
            sink += u;
        }
        elapsed = (now() - start) / BLOCK;
        best_step = elapsed < best_step ? elapsed : best_step;

        start = now();
        for (k = 0; k < BLOCK; ++k) {
            double *swap;
            for (j = 0; j < 3; ++j) {
                z[rows - 1 + j] = input_rows[3 * k + j];
            }
            /* Four rows at a time, each sum in column order: the plain-C kernel the core uses too. */
            for (i = 0; i + 4 <= rows; i += 4) {
                const double *r0 = W + i * cols, *r1 = r0 + cols, *r2 = r1 + cols, *r3 = r2 + cols;
                double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
                for (j = 0; j < cols; ++j) {
                    s0 += r0[j] * z[j];
                    s1 += r1[j] * z[j];
                    s2 += r2[j] * z[j];
                    s3 += r3[j] * z[j];
                }
                y[i] = s0;
                y[i + 1] = s1;
                y[i + 2] = s2;
                y[i + 3] = s3;
            }
            for (; i < rows; ++i) {
                double s = 0.0;
                for (j = 0; j < cols; ++j) {
                    s += W[i * cols + j] * z[j];
                }
                y[i] = s;
            }
            sink += y[rows - 1];
            swap = z;
            z = y;
            y = swap;
        }
        elapsed = (now() - start) / BLOCK;
        best_bare = elapsed < best_bare ? elapsed : best_bare;

        start = now();
        for (k = 0; k < BLOCK; ++k) {
            sink += rings_step(&r, input_rows + 3 * k);
        }
        elapsed = (now() - start) / BLOCK;
        best_rings = elapsed < best_rings ? elapsed : best_rings;
    }
    for (k = 0; k < n; ++k) {
        const double *row = input_rows + 3 * (k % BLOCK);
        double start = now(), elapsed;
        set_real(c, inputs, 3, row);
        do_step(c, (double)(BLOCKS * BLOCK + k) * ts, ts, fmi2True);
        elapsed = now() - start;
        worst = elapsed > worst ? elapsed : worst;
    }
    free_instance(c);
    printf("init %.9g\nstep %.9g\nbare %.9g\nrings %.9g\nworst %.9g\nsink %g\n", init, best_step, best_bare,
           best_rings, worst, sink);
    free(r.Ku);
    free(r.Kw);
    free(r.c);
    free(r.w);
    free(W);
    free(z);
    free(y);
    free(input_rows);
    return 0;
}

/* --- the bare loop of a co-simulation ------------------------------------------------------------------- */

#define MAX_FMUS 8
#define MAX_CALLS 64
#define MAX_SLOTS 256
#define LINE 8192

typedef struct loop_fmu {
    void *lib;
    fmi2Component c;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
} loop_fmu;

typedef struct loop_call {
    int fmu, set;
    size_t n;
    fmi2ValueReference vrs[MAX_SLOTS];
    int slots[MAX_SLOTS];  /* a get's first slot is slots[0]; a set's sources */
    double values[MAX_SLOTS];
} loop_call;

static loop_fmu fmus[MAX_FMUS];
static loop_call calls[MAX_CALLS];
static double slots[MAX_SLOTS];
static int fmu_count, call_count, slot_count, logged[MAX_SLOTS], log_count;

static void *must(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (p == NULL) {
        fprintf(stderr, "no %s\n", name);
        exit(3);
    }
    return p;
}

static void loop_fmu_line(char *rest, const fmi2CallbackFunctions *callbacks)
{
    char *binary = strtok(rest, " "), *guid = strtok(NULL, " "), *resources = strtok(NULL, " \n");
    loop_fmu *f = &fmus[fmu_count];
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    char name[16];
    f->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        fprintf(stderr, "cannot load %s\n", binary);
        exit(3);
    }
    *(void **)&instantiate = must(f->lib, "fmi2Instantiate");
    *(void **)&f->get_real = must(f->lib, "fmi2GetReal");
    *(void **)&f->set_real = must(f->lib, "fmi2SetReal");
    *(void **)&f->do_step = must(f->lib, "fmi2DoStep");
    snprintf(name, sizeof name, "fmu%d", fmu_count);
    f->c = instantiate(name, fmi2CoSimulation, guid, resources, callbacks, fmi2False, fmi2False);
    if (f->c == NULL) {
        exit(4);
    }
    *(void **)&setup = must(f->lib, "fmi2SetupExperiment");
    *(void **)&enter = must(f->lib, "fmi2EnterInitializationMode");
    setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(f->c);
    fmu_count += 1;
}

static void loop_param_line(char *rest)
{
    char *end;
    const loop_fmu *f = &fmus[strtol(rest, &end, 10)];
    char type = end[1];
    fmi2ValueReference vr = (fmi2ValueReference)strtoul(end + 3, &end, 10);
    char *value = *end == ' ' ? end + 1 : end;
    fmi2Status status;
    value[strcspn(value, "\n")] = '\0';
    if (type == 'R') {
        const fmi2Real x = strtod(value, NULL);
        status = f->set_real(f->c, &vr, 1, &x);
    } else if (type == 'I' || type == 'B') {
        const int x = atoi(value);
        fmi2SetIntegerTYPE *set_integer;
        *(void **)&set_integer = must(f->lib, type == 'I' ? "fmi2SetInteger" : "fmi2SetBoolean");
        status = set_integer(f->c, &vr, 1, &x);
    } else {
        const fmi2String x = value;
        fmi2SetStringTYPE *set_string;
        *(void **)&set_string = must(f->lib, "fmi2SetString");
        status = set_string(f->c, &vr, 1, &x);
    }
    if (status != fmi2OK) {
        fprintf(stderr, "param refused: %s\n", value);
        exit(5);
    }
}

static void loop_call_line(char *rest, int set)
{
    char *end;
    loop_call *call = &calls[call_count++];
    size_t i;
    call->set = set;
    call->fmu = (int)strtol(rest, &end, 10);
    call->n = (size_t)strtoul(end, &end, 10);
    for (i = 0; i < call->n; ++i) {
        call->vrs[i] = (fmi2ValueReference)strtoul(end, &end, 10);
    }
    if (set) {
        for (i = 0; i < call->n; ++i) {
            call->slots[i] = (int)strtol(end, &end, 10);
        }
    } else {
        call->slots[0] = slot_count;
        slot_count += (int)call->n;
    }
}

static int exchange(void)
{
    int i;
    size_t m;
    for (i = 0; i < call_count; ++i) {
        loop_call *call = &calls[i];
        const loop_fmu *f = &fmus[call->fmu];
        if (call->set) {
            for (m = 0; m < call->n; ++m) {
                call->values[m] = slots[call->slots[m]];
            }
            if (f->set_real(f->c, call->vrs, call->n, call->values) > fmi2Warning) {
                return 1;
            }
        } else if (f->get_real(f->c, call->vrs, call->n, slots + call->slots[0]) > fmi2Warning) {
            return 1;
        }
    }
    return 0;
}

static int loop_main(int argc, char **argv)
{
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    char line[LINE], *end;
    FILE *plan;
    long steps, blocks, k, b;
    int i, j;
    double step_size, best = 1e30, *rows;
    if (argc != 6 || (plan = fopen(argv[2], "r")) == NULL) {
        fprintf(stderr, "usage: see the comment at the top\n");
        return 2;
    }
    steps = atol(argv[3]);
    blocks = atol(argv[4]);
    step_size = strtod(argv[5], NULL);
    while (fgets(line, sizeof line, plan) != NULL) {
        if (strncmp(line, "fmu ", 4) == 0) {
            loop_fmu_line(line + 4, &callbacks);
        } else if (strncmp(line, "param ", 6) == 0) {
            loop_param_line(line + 6);
        } else if (strncmp(line, "get ", 4) == 0) {
            loop_call_line(line + 4, 0);
        } else if (strncmp(line, "set ", 4) == 0) {
            loop_call_line(line + 4, 1);
        } else if (strncmp(line, "log ", 4) == 0) {
            char *p = line + 4;
            long slot;
            while ((slot = strtol(p, &end, 10)), end != p) {
                logged[log_count++] = (int)slot;
                p = end;
            }
        }
    }
    fclose(plan);
    if (exchange() != 0) { /* the initial exchange, in initialization mode */
        return 6;
    }
    for (i = 0; i < fmu_count; ++i) {
        fmi2ExitInitializationModeTYPE *exit_init;
        *(void **)&exit_init = must(fmus[i].lib, "fmi2ExitInitializationMode");
        if (exit_init(fmus[i].c) != fmi2OK) {
            return 5;
        }
    }
    rows = malloc(sizeof(double) * (size_t)(steps * log_count));
    for (b = 0; b < blocks; ++b) {
        const double start = now();
        double elapsed;
        for (k = b * steps; k < (b + 1) * steps; ++k) {
            double *row = rows + (k - b * steps) * log_count;
            const double t = (double)k * step_size;
            if (k > 0 && exchange() != 0) {
                return 7;
            }
            for (j = 0; j < log_count; ++j) {
                row[j] = slots[logged[j]];
            }
            for (i = 0; i < fmu_count; ++i) {
                if (fmus[i].do_step(fmus[i].c, t, step_size, fmi2True) > fmi2Warning) {
                    return 8;
                }
            }
        }
        elapsed = (now() - start) / (double)steps;
        best = elapsed < best ? elapsed : best;
        if (b == 0) {
            printf("row");
            for (j = 0; j < log_count; ++j) {
                printf(" %.17g", rows[(steps - 1) * log_count + j]);
            }
            printf("\n");
        }
    }
    printf("loop %.9g\n", best);
    free(rows);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "loop") == 0) {
        return loop_main(argc, argv);
    }
    return controller_main(argc, argv);
}
