#include "semihost.h"

#include <string.h>

static long sh_call(long op, void *args) {
    register long r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = args;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int sh_open(const char *path, int mode) {
    long a[3];
    a[0] = (long)path;
    a[1] = mode;
    a[2] = (long)strlen(path);
    return (int)sh_call(0x01, a);
}

int sh_close(int fd) {
    long a[1];
    a[0] = fd;
    return (int)sh_call(0x02, a);
}

size_t sh_write(int fd, const void *buf, size_t len) {
    long a[3];
    a[0] = fd;
    a[1] = (long)buf;
    a[2] = (long)len;
    return (size_t)sh_call(0x05, a);
}

size_t sh_read(int fd, void *buf, size_t len) {
    long a[3];
    a[0] = fd;
    a[1] = (long)buf;
    a[2] = (long)len;
    return (size_t)sh_call(0x06, a);
}

long sh_flen(int fd) {
    long a[1];
    a[0] = fd;
    return sh_call(0x0c, a);
}

void sh_exit(int ok) {
    /* SYS_EXIT with ADP_Stopped_ApplicationExit or ADP_Stopped_RunTimeErrorUnknown. */
    sh_call(0x18, (void *)(ok ? 0x20026L : 0x20023L));
    for (;;) {
    }
}
