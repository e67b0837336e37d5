// Reference engine: the MatIEC-compiled C of a program, stepped scan by scan
// without the OpenPLC runtime. Located variables get storage and pointers the
// way OpenPLC's glue_generator gives them (glueVars.cpp), and one scan is what
// OpenPLC's main loop does: config_run__(tick++), then updateTime().
// Built into a shared library with the program's Config0.c and Res0.c; the
// Python side (sim_plc/matiec/engine.py) reads and writes the located
// variables through the table below.
#include "iec_std_lib.h"

TIME __CURRENT_TIME;
extern unsigned long long common_ticktime__;
void config_init__(void);          // Config0.c, compiled as C++ like OpenPLC does
void config_run__(unsigned long tick);

#define __LOCATED_VAR(type, name, ...) type __##name;
#include "LOCATED_VARIABLES.h"
#undef __LOCATED_VAR
#define __LOCATED_VAR(type, name, ...) type* name = &__##name;
#include "LOCATED_VARIABLES.h"
#undef __LOCATED_VAR

struct located { const char *name; const char *type; void *ptr; unsigned size; };

static located table[] = {
#define __LOCATED_VAR(type, name, ...) {#name, #type, &__##name, sizeof(type)},
#include "LOCATED_VARIABLES.h"
#undef __LOCATED_VAR
    {0, 0, 0, 0}
};

// The TCP blocks of OpenPLC's library call these; the reference engine has no network,
// so a program that uses them sees every connection refused.
int connect_to_tcp_server(uint8_t *, uint16_t, int) { return -1; }
int send_tcp_message(uint8_t *, size_t, int) { return -1; }
int receive_tcp_message(uint8_t *, size_t, int) { return -1; }
int close_tcp_connection(int) { return -1; }

static unsigned long tick_count;
static unsigned long long tick_ns;   // the clock's step per scan: the program's task tick unless set

static void update_time() {
    // glueVars.cpp's updateTime(): the clock advances by the task tick after each scan
    __CURRENT_TIME.tv_sec += tick_ns / 1000000000ULL;
    __CURRENT_TIME.tv_nsec += tick_ns % 1000000000ULL;
    if (__CURRENT_TIME.tv_nsec >= 1000000000ULL) {
        __CURRENT_TIME.tv_nsec -= 1000000000ULL;
        __CURRENT_TIME.tv_sec += 1;
    }
}

extern "C" {

int ref_count() { return sizeof(table) / sizeof(table[0]) - 1; }
const char *ref_name(int i) { return table[i].name; }
const char *ref_type(int i) { return table[i].type; }
void *ref_ptr(int i) { return table[i].ptr; }
unsigned ref_size(int i) { return table[i].size; }
unsigned long long ref_tick_ns() { return tick_ns ? tick_ns : common_ticktime__; }
// A single-task program run at another interval (a lab run at 1 ms): every tick runs the task,
// so stepping the clock by ns instead of the configured tick is that task at ns.
void ref_set_tick_ns(unsigned long long ns) { tick_ns = ns; }

void ref_init() {
    // every located variable starts at 0, as in a freshly started runtime, then the program's init
    for (int i = 0; table[i].name; i++) memset(table[i].ptr, 0, table[i].size);
    __CURRENT_TIME.tv_sec = 0;
    __CURRENT_TIME.tv_nsec = 0;
    tick_count = 0;
    if (!tick_ns) tick_ns = common_ticktime__;
    config_init__();
}

void ref_scan(unsigned n) {
    for (unsigned k = 0; k < n; k++) {
        config_run__(tick_count++);
        update_time();
    }
}

unsigned long ref_ticks() { return tick_count; }

// A whole trace in one call: before scan s, event e with ev_scan[e] == s writes the raw value
// ev_val[e] (its first `size` bytes, little-endian) into variable ev_idx[e]; after each scan every
// located variable is copied out, 8 raw bytes each, into out[s * ref_count() + i].
void ref_run(unsigned nscans, unsigned nev, const unsigned *ev_scan, const int *ev_idx,
             const unsigned long long *ev_val, unsigned long long *out) {
    int nvars = ref_count();
    unsigned e = 0;
    for (unsigned s = 0; s < nscans; s++) {
        for (; e < nev && ev_scan[e] == s; e++) memcpy(table[ev_idx[e]].ptr, &ev_val[e], table[ev_idx[e]].size);
        config_run__(tick_count++);
        update_time();
        unsigned long long *row = out + (unsigned long long)s * nvars;
        for (int i = 0; i < nvars; i++) {
            row[i] = 0;
            memcpy(&row[i], table[i].ptr, table[i].size);
        }
    }
}

}
