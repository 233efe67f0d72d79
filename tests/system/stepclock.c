/* stepclock: the wall clock of one process, stepped at run time by a test.
 *
 * Loaded with LD_PRELOAD into a process, it adds an offset (ns) to CLOCK_REALTIME (and to
 * CLOCK_REALTIME_COARSE, CLOCK_TAI, gettimeofday, time, timespec_get). The offset is an int64
 * in a file named by $STEPCLOCK_FILE, mapped shared: the test steps the clock with one aligned
 * 8-byte store. CLOCK_MONOTONIC, and every sleep, wait and poll, are untouched.
 *
 * Debian's libfaketime cannot do this with Python 3.11: with FAKETIME_DONT_FAKE_MONOTONIC,
 * every time.sleep() raises EINVAL; without it, threading.Event.wait() hangs.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

static const int64_t *offset_ns;
static int (*real_clock_gettime)(clockid_t, struct timespec *);

static void init(void) {
    real_clock_gettime = (int (*)(clockid_t, struct timespec *))dlsym(RTLD_NEXT, "clock_gettime");
    const char *path = getenv("STEPCLOCK_FILE");
    int fd = path ? open(path, O_RDONLY | O_CLOEXEC) : -1;
    if (fd < 0) return;
    void *m = mmap(NULL, sizeof(int64_t), PROT_READ, MAP_SHARED, fd, 0);
    close(fd);
    if (m != MAP_FAILED) offset_ns = (const int64_t *)m;
}

__attribute__((constructor)) static void load(void) {
    if (real_clock_gettime == NULL) init();
}

int clock_gettime(clockid_t clk, struct timespec *ts) {
    if (real_clock_gettime == NULL) init();
    int r = real_clock_gettime(clk, ts);
    int64_t o = offset_ns ? __atomic_load_n(offset_ns, __ATOMIC_ACQUIRE) : 0;
    if (r != 0 || o == 0 || !(clk == CLOCK_REALTIME || clk == CLOCK_REALTIME_COARSE || clk == CLOCK_TAI)) return r;
    int64_t ns = (int64_t)ts->tv_sec * 1000000000LL + ts->tv_nsec + o;
    ts->tv_sec = ns / 1000000000LL;
    ts->tv_nsec = ns % 1000000000LL;
    return r;
}

int gettimeofday(struct timeval *restrict tv, void *restrict tz) {
    (void)tz;
    struct timespec ts;
    if (clock_gettime(CLOCK_REALTIME, &ts) != 0) return -1;
    tv->tv_sec = ts.tv_sec;
    tv->tv_usec = ts.tv_nsec / 1000;
    return 0;
}

time_t time(time_t *t) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    if (t != NULL) *t = ts.tv_sec;
    return ts.tv_sec;
}

int timespec_get(struct timespec *ts, int base) {
    if (base != TIME_UTC || clock_gettime(CLOCK_REALTIME, ts) != 0) return 0;
    return base;
}
