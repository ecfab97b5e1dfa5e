/* LD_PRELOAD library for tests/slurm/run.sh: the process SIGKILLs itself the moment an open()
 * has created one of its MCAP temporaries (.../mcap/.NAME.mcap.*.tmp). That is a
 * deterministic "killed while it wrote its MCAP files": the Parquet partitions are published,
 * an MCAP temporary is left behind, no shard manifest exists. (Polling for the temporary from
 * outside raced the writer: on the smoke pipeline it lives for about 15 ms.)
 *
 *   cc -shared -fPIC -o kill-at-mcap-temp.so kill-at-mcap-temp.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <fcntl.h>
#include <fnmatch.h>
#include <signal.h>
#include <stdarg.h>
#include <string.h>
#include <unistd.h>

/* fnmatch without FNM_PATHNAME or FNM_PERIOD: '*' also matches '/' and a leading '.'. */
static const char MCAP_TEMPORARY[] = "*/mcap/.*.mcap.*.tmp";

static void die_if_mcap_temporary(const char *path, int fd) {
    if (fd < 0 || path == NULL || fnmatch(MCAP_TEMPORARY, path, 0) != 0) {
        return;
    }
    static const char says[] = "killed wavestrike (SIGKILL) once it had created ";
    (void)!write(STDERR_FILENO, says, sizeof says - 1);
    (void)!write(STDERR_FILENO, path, strlen(path));
    (void)!write(STDERR_FILENO, "\n", 1);
    raise(SIGKILL);
}

/* The mode argument exists only when the flags create a file. */
static mode_t mode_of(int flags, va_list ap) {
    return (flags & (O_CREAT | O_TMPFILE)) ? (mode_t)va_arg(ap, int) : 0;
}

#define WRAP_OPEN(name)                                                                   \
    int name(const char *path, int flags, ...) {                                          \
        static int (*real)(const char *, int, ...);                                       \
        if (real == NULL) real = (int (*)(const char *, int, ...))dlsym(RTLD_NEXT, #name); \
        va_list ap;                                                                       \
        va_start(ap, flags);                                                              \
        mode_t mode = mode_of(flags, ap);                                                 \
        va_end(ap);                                                                       \
        int fd = real(path, flags, mode);                                                 \
        die_if_mcap_temporary(path, fd);                                                  \
        return fd;                                                                        \
    }

#define WRAP_OPENAT(name)                                                                   \
    int name(int dirfd, const char *path, int flags, ...) {                                 \
        static int (*real)(int, const char *, int, ...);                                    \
        if (real == NULL) real = (int (*)(int, const char *, int, ...))dlsym(RTLD_NEXT, #name); \
        va_list ap;                                                                         \
        va_start(ap, flags);                                                                \
        mode_t mode = mode_of(flags, ap);                                                   \
        va_end(ap);                                                                         \
        int fd = real(dirfd, path, flags, mode);                                            \
        die_if_mcap_temporary(path, fd);                                                    \
        return fd;                                                                          \
    }

WRAP_OPEN(open)
WRAP_OPEN(open64)
WRAP_OPENAT(openat)
WRAP_OPENAT(openat64)
