/* The allocator interface: every buffer of the core comes from here, at design or initialization.
 *
 * The FMI layer passes the host's callbacks (fmi2CallbackFunctions.allocateMemory/freeMemory) by a
 * two-line adapter with context = the callback struct; tests and tools use sp_libc_allocator().
 * Step functions never allocate.
 */
#ifndef SP_ALLOC_H
#define SP_ALLOC_H

#include <stddef.h>

typedef struct sp_allocator {
    /* calloc semantics: count objects of size bytes, zero-filled; NULL on failure. */
    void *(*allocate)(void *context, size_t count, size_t size);
    /* free semantics; must accept NULL. */
    void (*release)(void *context, void *pointer);
    void *context;
} sp_allocator;

/* An allocator over libc calloc/free (context unused). */
sp_allocator sp_libc_allocator(void);

/* count zeroed doubles (at least one, so that NULL always means failure). */
double *sp_allocate_doubles(const sp_allocator *allocator, size_t count);

/* count zeroed bytes (at least one). */
void *sp_allocate_bytes(const sp_allocator *allocator, size_t count);

/* Release pointer (NULL is fine). */
void sp_release(const sp_allocator *allocator, void *pointer);

#endif
