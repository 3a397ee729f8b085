/* The crash modes of the crash test FMUs (crash2, crash3): crash_now(mode) does what crash_mode
 * says: 1 dereferences a null pointer (SIGSEGV), 2 calls abort() (SIGABRT), 3 hangs (sleeps
 * forever), 4 calls _exit(7), 5 sends itself SIGKILL; any other mode returns. A model defines
 * _POSIX_C_SOURCE 200809L before it includes this header. */
#ifndef CRASH_H
#define CRASH_H

#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

/* volatile, so the compiler cannot prove the store faults and replace it with a trap */
static volatile int *volatile nowhere = 0;

static void crash_now(int mode) {
    switch (mode) {
    case 1: *nowhere = 42; break;
    case 2: abort();
    case 3: for (;;) sleep(1);
    case 4: _exit(7);
    case 5: raise(SIGKILL); break;
    default: break;
    }
}

#endif
