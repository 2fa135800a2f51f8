/* A minimal FMI 2.0 co-simulation host in C99, for the tests of the native FMUs: no Python in it.
 *
 * It reads a plan (a text file written by the test) and carries it out line by line:
 *   fmu NAME BINARY GUID RESOURCE_URI     load a binary (dlopen / LoadLibrary) and name its instance
 *   param NAME R|I|B|S VR VALUE           a start value, set in initialization mode
 *   init                                  instantiate, set up, enter and exit initialization (all FMUs)
 *   connect FROM VR TO VR                 one exchange of a Real output into a Real input, in this order
 *   log NAME VR                           a Real written in each row
 *   run STEPS STEP_SIZE                   exchange, write a row, step every FMU; STEPS times
 *   step NAME STEP_SIZE                   one fmi2DoStep with this step size (the status is printed)
 *   free                                  terminate and free every instance, unload; new fmu lines may follow
 * Output on stdout: "status PHASE NAME CODE" lines, "log NAME STATUS CATEGORY MESSAGE" for every
 * message the FMUs log, "row t v..." for each row (%.17g), "run allocations N logs M" after a run
 * (the FMUs' calls of allocateMemory and of the logger while it stepped), and "maps libpython N" at
 * the end on Linux.
 * Exit code 0 unless the host itself failed (a missing file or symbol, a malformed plan).
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
#define open_library(path) LoadLibraryA(path)
#define find_symbol(lib, name) ((void *)GetProcAddress((lib), (name)))
#define close_library(lib) FreeLibrary(lib)
#else
#include <dlfcn.h>
typedef void *library;
#define open_library(path) dlopen((path), RTLD_NOW | RTLD_LOCAL)
#define find_symbol(lib, name) dlsym((lib), (name))
#define close_library(lib) dlclose(lib)
#endif

#include "fmi2FunctionTypes.h"

#define MAX_FMUS 8
#define MAX_ITEMS 64
#define LINE 4096

typedef struct fmu {
    char name[LINE];
    library lib;
    char guid[LINE];
    char resources[LINE];
    fmi2Component c;
    int initialized;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetStringTYPE *set_string;
    fmi2DoStepTYPE *do_step;
} fmu;

typedef struct param {
    int fmu;
    char type;
    fmi2ValueReference vr;
    char value[LINE];
} param;

typedef struct item {
    int from, to;
    fmi2ValueReference from_vr, to_vr;
} item;

static fmu fmus[MAX_FMUS];
static int fmu_count;
static param params[MAX_ITEMS];
static int param_count;
static item connections[MAX_ITEMS], logged[MAX_ITEMS];
static int connection_count, log_count;

static long log_count_total; /* messages logged by the FMUs */

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    char text[8192];
    va_list args;
    (void)env;
    log_count_total += 1;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    printf("log %s %d %s %s\n", instance ? instance : "?", (int)status, category ? category : "?", text);
}

static long allocations; /* calls of the allocator below, to show that stepping allocates nothing */

static void *counting_calloc(size_t count, size_t size)
{
    allocations += 1;
    return calloc(count, size);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, counting_calloc, free, NULL, NULL};

static int find_fmu(const char *name)
{
    int i;
    for (i = 0; i < fmu_count; ++i) {
        if (strcmp(fmus[i].name, name) == 0) {
            return i;
        }
    }
    fprintf(stderr, "host: no FMU named %s\n", name);
    exit(3);
}

static void *symbol(fmu *f, const char *name)
{
    void *p = find_symbol(f->lib, name);
    if (p == NULL) {
        fprintf(stderr, "host: %s has no %s\n", f->name, name);
        exit(3);
    }
    return p;
}

static void load(const char *name, const char *binary, const char *guid, const char *resources)
{
    fmu *f = &fmus[fmu_count];
    memset(f, 0, sizeof *f);
    snprintf(f->name, sizeof f->name, "%s", name);
    snprintf(f->guid, sizeof f->guid, "%s", guid);
    snprintf(f->resources, sizeof f->resources, "%s", resources);
    f->lib = open_library(binary);
    if (f->lib == NULL) {
        fprintf(stderr, "host: cannot load %s\n", binary);
        exit(3);
    }
    *(void **)&f->instantiate = symbol(f, "fmi2Instantiate");
    *(void **)&f->free_instance = symbol(f, "fmi2FreeInstance");
    *(void **)&f->setup = symbol(f, "fmi2SetupExperiment");
    *(void **)&f->enter = symbol(f, "fmi2EnterInitializationMode");
    *(void **)&f->exit_init = symbol(f, "fmi2ExitInitializationMode");
    *(void **)&f->terminate = symbol(f, "fmi2Terminate");
    *(void **)&f->get_real = symbol(f, "fmi2GetReal");
    *(void **)&f->set_real = symbol(f, "fmi2SetReal");
    *(void **)&f->set_integer = symbol(f, "fmi2SetInteger");
    *(void **)&f->set_boolean = symbol(f, "fmi2SetBoolean");
    *(void **)&f->set_string = symbol(f, "fmi2SetString");
    *(void **)&f->do_step = symbol(f, "fmi2DoStep");
    fmu_count += 1;
}

static void set_param(const param *p)
{
    fmu *f = &fmus[p->fmu];
    fmi2Status status = fmi2OK;
    if (p->type == 'R') {
        const fmi2Real x = strtod(p->value, NULL);
        status = f->set_real(f->c, &p->vr, 1, &x);
    } else if (p->type == 'I' || p->type == 'B') {
        const int x = atoi(p->value);
        status = p->type == 'I' ? f->set_integer(f->c, &p->vr, 1, &x) : f->set_boolean(f->c, &p->vr, 1, &x);
    } else {
        const fmi2String x = p->value;
        status = f->set_string(f->c, &p->vr, 1, &x);
    }
    printf("status set %s %d\n", f->name, (int)status);
}

static void init_all(void)
{
    fmi2Status status;
    int i, j;
    for (i = 0; i < fmu_count; ++i) {
        fmu *f = &fmus[i];
        f->c = f->instantiate(f->name, fmi2CoSimulation, f->guid, f->resources, &CALLBACKS, fmi2False, fmi2False);
        printf("status instantiate %s %d\n", f->name, f->c == NULL ? 3 : 0);
        if (f->c == NULL) {
            continue;
        }
        printf("status setup %s %d\n", f->name, (int)f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        printf("status enter %s %d\n", f->name, (int)f->enter(f->c));
        for (j = 0; j < param_count; ++j) {
            if (params[j].fmu == i) {
                set_param(&params[j]);
            }
        }
        status = f->exit_init(f->c);
        f->initialized = status == fmi2OK;
        printf("status exit %s %d\n", f->name, (int)status);
    }
}

static void exchange_and_row(double t)
{
    int i;
    for (i = 0; i < connection_count; ++i) {
        const item *c = &connections[i];
        fmi2Real x;
        fmus[c->from].get_real(fmus[c->from].c, &c->from_vr, 1, &x);
        fmus[c->to].set_real(fmus[c->to].c, &c->to_vr, 1, &x);
    }
    printf("row %.17g", t);
    for (i = 0; i < log_count; ++i) {
        fmi2Real x;
        fmus[logged[i].from].get_real(fmus[logged[i].from].c, &logged[i].from_vr, 1, &x);
        printf(" %.17g", x);
    }
    printf("\n");
}

static void run(long steps, double h)
{
    const long allocations_before = allocations, logs_before = log_count_total;
    long k;
    int i;
    for (k = 0; k < steps; ++k) {
        const double t = (double)k * h;
        exchange_and_row(t);
        for (i = 0; i < fmu_count; ++i) {
            const fmi2Status status = fmus[i].do_step(fmus[i].c, t, h, fmi2True);
            if (status != fmi2OK) {
                printf("status step %s %d\n", fmus[i].name, (int)status);
                return;
            }
        }
    }
    printf("status run all 0\n");
    printf("run allocations %ld logs %ld\n", allocations - allocations_before, log_count_total - logs_before);
}

static void free_all(void)
{
    int i;
    for (i = 0; i < fmu_count; ++i) {
        if (fmus[i].c != NULL) {
            if (fmus[i].initialized) {
                fmus[i].terminate(fmus[i].c);
            }
            fmus[i].free_instance(fmus[i].c);
        }
        close_library(fmus[i].lib);
    }
    fmu_count = param_count = connection_count = log_count = 0;
}

static void report_maps(void)
{
#ifndef _WIN32
    FILE *maps = fopen("/proc/self/maps", "r");
    char line[LINE];
    int count = 0;
    if (maps == NULL) {
        return;
    }
    while (fgets(line, sizeof line, maps) != NULL) {
        count += strstr(line, "libpython") != NULL;
    }
    fclose(maps);
    printf("maps libpython %d\n", count);
#endif
}

int main(int argc, char **argv)
{
    char line[2 * LINE];
    FILE *plan;
    if (argc != 2 || (plan = fopen(argv[1], "r")) == NULL) {
        fprintf(stderr, "usage: host PLAN\n");
        return 2;
    }
    while (fgets(line, sizeof line, plan) != NULL) {
        char a[LINE], b[LINE], c[LINE], d[LINE];
        line[strcspn(line, "\r\n")] = '\0';
        if (sscanf(line, "fmu %s %s %s %s", a, b, c, d) == 4) {
            load(a, b, c, d);
        } else if (sscanf(line, "param %s %s %s %[^\n]", a, b, c, d) >= 3) {
            param *p = &params[param_count++];
            p->fmu = find_fmu(a);
            p->type = b[0];
            p->vr = (fmi2ValueReference)strtoul(c, NULL, 10);
            if (sscanf(line, "param %*s %*s %*s %[^\n]", p->value) != 1) {
                p->value[0] = '\0';
            }
        } else if (strcmp(line, "init") == 0) {
            init_all();
        } else if (sscanf(line, "connect %s %s %s %s", a, b, c, d) == 4) {
            item *it = &connections[connection_count++];
            it->from = find_fmu(a);
            it->from_vr = (fmi2ValueReference)strtoul(b, NULL, 10);
            it->to = find_fmu(c);
            it->to_vr = (fmi2ValueReference)strtoul(d, NULL, 10);
        } else if (sscanf(line, "log %s %s", a, b) == 2) {
            item *it = &logged[log_count++];
            it->from = find_fmu(a);
            it->from_vr = (fmi2ValueReference)strtoul(b, NULL, 10);
        } else if (sscanf(line, "run %s %s", a, b) == 2) {
            run(strtol(a, NULL, 10), strtod(b, NULL));
        } else if (sscanf(line, "step %s %s", a, b) == 2) {
            fmu *f = &fmus[find_fmu(a)];
            printf("status step %s %d\n", f->name, (int)f->do_step(f->c, 0.0, strtod(b, NULL), fmi2True));
        } else if (strcmp(line, "free") == 0) {
            free_all();
        } else if (line[0] != '\0') {
            fprintf(stderr, "host: cannot read plan line: %s\n", line);
            return 3;
        }
        fflush(stdout);
    }
    fclose(plan);
    free_all();
    report_maps();
    return 0;
}
