// wake-floor, paced: ../shared/tools/wake-floor.c's futex ping-pong with a sleep to the
// next period before each round trip (as the stack's chain runs: one wake-up chain per
// period, idle in between) and, optionally, KIB KiB of memory read by the child on each
// turn (a working set that the idle time lets the host's other tenants evict). It tells
// what a hop costs at 1 kHz against 10 kHz on this machine (BENCHMARKS.md, issue 37).
// Build: cc -O2 -o wake-floor-paced tools/wake_floor_paced.c
// Usage: wake-floor-paced CPU_A CPU_B N fifo|other PERIOD_NS [KIB]
//   e.g. wake-floor-paced 1 1 3000 fifo 1000000 512
#define _GNU_SOURCE
#include <linux/futex.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static long long now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1000000000LL + t.tv_nsec;
}
static void pin(int c) {
  cpu_set_t s;
  CPU_ZERO(&s);
  CPU_SET(c, &s);
  sched_setaffinity(0, sizeof s, &s);
}
static void fifo(void) {
  struct sched_param p = {.sched_priority = 50};
  sched_setscheduler(0, SCHED_FIFO, &p);
}
static void fw(atomic_int *a, int v) { syscall(SYS_futex, a, FUTEX_WAIT, v, 0, 0, 0); }
static void fk(atomic_int *a) { syscall(SYS_futex, a, FUTEX_WAKE, 1, 0, 0, 0); }
static int cmp(const void *a, const void *b) {
  long long x = *(const long long *)a, y = *(const long long *)b;
  return x < y ? -1 : x > y;
}

int main(int argc, char **argv) {
  if (argc < 6) {
    fprintf(stderr, "usage: %s CPU_A CPU_B N fifo|other PERIOD_NS [KIB]\n", argv[0]);
    return 2;
  }
  int ca = atoi(argv[1]), cb = atoi(argv[2]), n = atoi(argv[3]);
  int rt = !strcmp(argv[4], "fifo");
  long long period = atoll(argv[5]);
  long words = argc > 6 ? atol(argv[6]) * 1024 / 8 : 0;
  if (n < 1 || period < 0 || words < 0) {
    fprintf(stderr, "N must be at least 1, PERIOD_NS and KIB not negative\n");
    return 2;
  }
  volatile long *buf = malloc((words + 1) * sizeof(long));
  long long *lat = malloc(sizeof(long long) * n);
  atomic_int *sh = mmap(0, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (!buf || !lat || sh == MAP_FAILED) {
    perror("allocating");
    return 1;
  }
  for (long k = 0; k < words; k++) buf[k] = k;
  atomic_int *a = sh, *b = sh + 16;
  pid_t pid = fork();
  if (pid == 0) {
    pin(cb);
    if (rt) fifo();
    for (int i = 0; i < n; i++) {
      while (atomic_load(a) == i * 2) fw(a, i * 2);
      long acc = 0;
      for (long k = 0; k < words; k += 8) acc += buf[k];  // one read per cache line
      buf[0] = acc;
      atomic_store(b, i * 2 + 2);
      fk(b);
    }
    _exit(0);
  }
  pin(ca);
  if (rt) fifo();
  usleep(100000);
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  for (int i = 0; i < n; i++) {
    if (period > 0) {
      next.tv_nsec += period;
      while (next.tv_nsec >= 1000000000) {
        next.tv_nsec -= 1000000000;
        next.tv_sec++;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, 0);
    }
    long long t0 = now();
    atomic_store(a, i * 2 + 2);
    fk(a);
    while (atomic_load(b) == i * 2) fw(b, i * 2);
    lat[i] = now() - t0;
  }
  waitpid(pid, 0, 0);
  qsort(lat, n, sizeof(long long), cmp);
  printf("futex cpus %d,%d %s period %lld ns working set %ld KiB: one-way p50 %.2f us p99 %.2f us max %.1f us\n",
         ca, cb, rt ? "fifo" : "other", period, words * 8 / 1024, lat[n / 2] / 2000.0,
         lat[n * 99 / 100] / 2000.0, lat[n - 1] / 2000.0);
  return 0;
}
