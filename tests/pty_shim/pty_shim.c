/* Test-only LD_PRELOAD shim: lets the real libserialport 0.1.1 open
 * pseudo-terminals, which it refuses twice (docs/development.md):
 *  - sp_get_port_by_name looks the port up under /sys/class/tty/<name>, which
 *    ptys lack: the shim answers that lookup (an lstat and a readlink) for
 *    /sys/class/tty/pts/N as a virtual tty would;
 *  - sp_open reads the modem lines (TIOCMGET), which a pty does not have: the
 *    shim answers "no lines set" when the kernel says ENOTTY, and accepts
 *    setting them.
 * Everything else goes to the C library unchanged. Never linked into the
 * product. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

static const char kPtsDir[] = "/sys/class/tty/pts/";

/* dlsym returns an object pointer; POSIX's way to make it a function
   pointer, which ISO C does not allow by a cast. */
#define RESOLVE(fn, name) memcpy(&(fn), &(void*){dlsym(RTLD_NEXT, name)}, sizeof(fn))

static int is_pts_entry(const char* path) { return path && strncmp(path, kPtsDir, sizeof kPtsDir - 1) == 0; }

/* glibc 2.36's libserialport binary calls the versioned __lxstat. */
int __lxstat(int ver, const char* path, struct stat* st) {
  static int (*real)(int, const char*, struct stat*);
  if (!real) RESOLVE(real, "__lxstat");
  if (is_pts_entry(path)) {
    memset(st, 0, sizeof *st);
    st->st_mode = S_IFLNK | 0777;
    return 0;
  }
  return real(ver, path, st);
}

ssize_t readlink(const char* path, char* buf, size_t size) {
  static ssize_t (*real)(const char*, char*, size_t);
  if (!real) RESOLVE(real, "readlink");
  if (is_pts_entry(path)) {
    static const char target[] = "../../devices/virtual/tty/pts";
    size_t n = sizeof target - 1;
    if (n > size) n = size;
    memcpy(buf, target, n);
    return (ssize_t)n;
  }
  return real(path, buf, size);
}

int ioctl(int fd, unsigned long request, ...) {
  static int (*real)(int, unsigned long, void*);
  if (!real) RESOLVE(real, "ioctl");
  va_list ap;
  va_start(ap, request);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  const int r = real(fd, request, arg);
  if (r < 0 && errno == ENOTTY && isatty(fd) &&
      (request == TIOCMGET || request == TIOCMSET || request == TIOCMBIS || request == TIOCMBIC)) {
    if (request == TIOCMGET) *(int*)arg = 0;
    return 0;
  }
  return r;
}
