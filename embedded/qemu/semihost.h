/* ARM semihosting (the Arm "Semihosting for AArch32 and AArch64" spec):
 * the few calls the harness needs, through BKPT 0xAB on M-profile. */
#ifndef LANECAST_SEMIHOST_H
#define LANECAST_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* Opens `path` ("rb" = 1, "wb" = 5; ":tt" with 4 is stdout, 8 stderr). */
int sh_open(const char *path, int mode);
int sh_close(int fd);
/* Bytes not written (0 on success). */
size_t sh_write(int fd, const void *buf, size_t len);
/* Bytes not read (0 when all of them were). */
size_t sh_read(int fd, void *buf, size_t len);
/* The file's length, or -1. */
long sh_flen(int fd);
/* Ends the emulation: QEMU exits 0 when ok, 1 otherwise. */
__attribute__((noreturn)) void sh_exit(int ok);

#endif
