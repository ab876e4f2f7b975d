/* Race amplifier and detector for Mesa llvmpipe's fences (marl_land.bench.memcheck, tests/test_gl.py).
 *
 * Preloaded into a process (LD_PRELOAD), it makes every rasterizer thread of llvmpipe (threads named
 * "llvmpipe-N") sleep AMPLIFY_NS nanoseconds (default 200 us) before it releases a mutex, so that whatever
 * another thread does while that mutex is still held happens every frame instead of once in a long run.
 * Built with -DREPORT_FREES it also wraps free(): a block that holds a mutex which a rasterizer thread
 * has yet to release is reported on standard error ("RACE: ..."), with the freeing thread's stack. Mesa's
 * fence race is exactly that: the drawing thread frees a struct lp_fence (112 bytes, its mutex at +8)
 * that a rasterizer thread is still unlocking (marl_land/sim/gl.py). Without -DREPORT_FREES it only
 * widens the window, for valgrind (which replaces free itself) to report the write.
 *
 * Written by hand: no tool widens a race inside a closed library's threads, and the check needs the
 * addresses of the mutexes in flight, which only an interposer of pthread_mutex_unlock sees.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef REPORT_FREES
#include <execinfo.h>
#include <malloc.h>
#include <stdio.h>
#include <unistd.h>
extern void __libc_free(void *);
#endif

#define SLOTS 64

static int (*real_unlock)(pthread_mutex_t *);
static __thread int rasterizer = -1; /* -1: not looked up yet */
static long amplify_ns = 200000;
static _Atomic(uintptr_t) in_flight[SLOTS]; /* mutexes a rasterizer thread is about to release */
static _Atomic long reports;

static int is_rasterizer(void) {
    if (rasterizer < 0) {
        char name[16] = {0};
        rasterizer = pthread_getname_np(pthread_self(), name, sizeof name) == 0 &&
                     strncmp(name, "llvmpipe-", 9) == 0;
    }
    return rasterizer;
}

int pthread_mutex_unlock(pthread_mutex_t *mutex) {
    if (!real_unlock) {
        real_unlock = (int (*)(pthread_mutex_t *))dlsym(RTLD_NEXT, "pthread_mutex_unlock");
        const char *ns = getenv("AMPLIFY_NS");
        if (ns) amplify_ns = atol(ns);
    }
    if (!is_rasterizer()) return real_unlock(mutex);
    int slot = -1;
    for (int i = 0; i < SLOTS && slot < 0; i++) {
        uintptr_t none = 0;
        if (atomic_compare_exchange_strong(&in_flight[i], &none, (uintptr_t)mutex)) slot = i;
    }
    struct timespec pause = {0, amplify_ns};
    nanosleep(&pause, NULL);
    int result = real_unlock(mutex);
    if (slot >= 0) atomic_store(&in_flight[slot], 0);
    return result;
}

#ifdef REPORT_FREES
void free(void *block) {
    if (block) {
        uintptr_t lo = (uintptr_t)block, hi = lo + malloc_usable_size(block);
        for (int i = 0; i < SLOTS; i++) {
            uintptr_t m = atomic_load(&in_flight[i]);
            if (m < lo || m >= hi) continue;
            long n = atomic_fetch_add(&reports, 1) + 1;
            char line[256];
            int len = snprintf(line, sizeof line,
                               "RACE: thread %d frees %p (%zu bytes) while a llvmpipe thread still has to "
                               "release the mutex at +%zu (report %ld)\n",
                               (int)gettid(), block, malloc_usable_size(block), (size_t)(m - lo), n);
            if (write(2, line, len) < 0) break;
            if (n == 1) { /* the first report's stack: who frees it */
                void *frames[24];
                backtrace_symbols_fd(frames, backtrace(frames, 24), 2);
            }
        }
    }
    __libc_free(block);
}
#endif
