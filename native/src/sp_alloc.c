#include "sp_alloc.h"

#include <stdlib.h>

static void *libc_allocate(void *context, size_t count, size_t size)
{
    (void)context;
    return calloc(count, size);
}

static void libc_release(void *context, void *pointer)
{
    (void)context;
    free(pointer);
}

sp_allocator sp_libc_allocator(void)
{
    sp_allocator allocator;
    allocator.allocate = libc_allocate;
    allocator.release = libc_release;
    allocator.context = NULL;
    return allocator;
}

double *sp_allocate_doubles(const sp_allocator *allocator, size_t count)
{
    return (double *)allocator->allocate(allocator->context, count ? count : 1, sizeof(double));
}

void *sp_allocate_bytes(const sp_allocator *allocator, size_t count)
{
    return allocator->allocate(allocator->context, count ? count : 1, 1);
}

void sp_release(const sp_allocator *allocator, void *pointer)
{
    if (allocator != NULL && pointer != NULL) {
        allocator->release(allocator->context, pointer);
    }
}
