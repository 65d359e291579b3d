/*
 * A stand-in for the NI-DAQmx C library: the eleven functions wtdaq calls,
 * with the signatures of NI's NIDAQmx.h, and a simulated device behind them.
 * Written for the wtdaq tests (docs/acquisition.md, "The NI-DAQmx stand-in");
 * it is part of wtdaq and carries its licence. Not NI code.
 *
 * The device: analog inputs DevN/ai0 .. DevN/ai15 on any device name, a
 * sample clock coerced to 20 MHz / round(20 MHz / rate) (as a real
 * timebase divides), samples produced at the clock's pace times
 * WTDAQ_STUB_SPEED (default 1) since StartTask, and an input buffer
 * (DAQmxCfgInputBuffer, default 10 s of samples) that overflows when the
 * reader falls behind. A device runs one task at a time: starting a second
 * task on it fails with -50103 (the resource is reserved), as NI-DAQmx does.
 *
 * The signal: with WTDAQ_STUB_FEED naming a file, scans of volts played in
 * order (the file: the ASCII line "wtdaq-stub-feed/1 CHANNELS\n", then
 * little-endian float64 volts, scan after scan; the last scan is held when
 * the file ends); otherwise channel c of scan k reads
 * 0.1 (c + 1) + 0.01 sin(2 pi k / 1000).
 *
 * Faults, WTDAQ_STUB_FAULTS: a comma-separated list, each once, at device
 * seconds since the first StartTask:
 *   overflow@T+L     at T the buffer overflows (-200279); the L seconds
 *                    after T are lost (the read returns after L / speed s)
 *   stall@T+D        the clock stops at T for D device seconds: reads time out (-200284)
 *   error@T:CODE     a read returns CODE (negative: an error, positive: a warning)
 * WTDAQ_STUB_RESERVED=DEV: the device is in use by another program (-50103).
 * WTDAQ_STUB_REPORT=FILE: when a task is cleared, the line "scans N" (the
 * scans per channel its reads handed out) is appended to FILE, so a test can
 * check that every scan read was recorded.
 */

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#define CALL __stdcall
#include <windows.h>
#else
#define EXPORT __attribute__((visibility("default")))
#define CALL
#include <pthread.h>
#include <unistd.h>
#endif

typedef int32_t int32;
typedef uint32_t uInt32;
typedef uint64_t uInt64;
typedef double float64;
typedef uInt32 bool32;
typedef void *TaskHandle;

#define MAX_CHANS 64
#define MAX_TASKS 16
#define MAX_FAULTS 16
#define N_AI 16

typedef struct {
    char kind; /* 'o' overflow, 's' stall, 'e' error */
    double at, len;
    int32 code;
    int done;
} Fault;

typedef struct {
    int used;
    char device[64];
    int nchan;
    int chan_index[MAX_CHANS];
    double rate;
    int timed;
    uInt64 bufsize;
    int running;
    double t0;        /* host time of StartTask */
    uInt64 read;      /* scans handed out since start */
    uInt64 base;      /* scans produced before this start (feed position) */
} Task;

static Task tasks[MAX_TASKS];
static char last_error[1024];
static Fault faults[MAX_FAULTS];
static int nfaults = -1;
static double first_start = -1.0;
static double stall_shift = 0.0; /* device seconds the clock stood still */
static double *feed = NULL;
static int feed_width = 0;
static uInt64 feed_scans = 0;
static int feed_loaded = 0;

static double now_s(void) {
#ifdef _WIN32
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart / (double)f.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
#endif
}

static void sleep_s(double s) {
    if (s <= 0) return;
#ifdef _WIN32
    Sleep((DWORD)(s * 1000.0));
#else
    struct timespec ts;
    ts.tv_sec = (time_t)s;
    ts.tv_nsec = (long)((s - (double)ts.tv_sec) * 1e9);
    nanosleep(&ts, NULL);
#endif
}

static double speed(void) {
    const char *s = getenv("WTDAQ_STUB_SPEED");
    double v = s ? atof(s) : 1.0;
    return v > 0 ? v : 1.0;
}

static void set_error(const char *msg) {
    snprintf(last_error, sizeof last_error, "%s", msg);
}

static void load_faults(void) {
    if (nfaults >= 0) return;
    nfaults = 0;
    const char *s = getenv("WTDAQ_STUB_FAULTS");
    if (!s) return;
    char buf[1024];
    snprintf(buf, sizeof buf, "%s", s);
    for (char *tok = strtok(buf, ","); tok && nfaults < MAX_FAULTS; tok = strtok(NULL, ",")) {
        Fault f = {0};
        if (sscanf(tok, "overflow@%lf+%lf", &f.at, &f.len) == 2) f.kind = 'o';
        else if (sscanf(tok, "stall@%lf+%lf", &f.at, &f.len) == 2) f.kind = 's';
        else if (sscanf(tok, "error@%lf:%d", &f.at, &f.code) == 2) f.kind = 'e';
        else continue;
        faults[nfaults++] = f;
    }
}

static void load_feed(void) {
    if (feed_loaded) return;
    feed_loaded = 1;
    const char *path = getenv("WTDAQ_STUB_FEED");
    if (!path) return;
    FILE *f = fopen(path, "rb");
    if (!f) return;
    char head[64] = {0};
    if (!fgets(head, sizeof head, f) || sscanf(head, "wtdaq-stub-feed/1 %d", &feed_width) != 1 || feed_width <= 0) {
        fclose(f);
        feed_width = 0;
        return;
    }
    long start = ftell(f);
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f) - start;
    fseek(f, start, SEEK_SET);
    feed_scans = (uInt64)(bytes / (long)(8 * feed_width));
    feed = malloc((size_t)(feed_scans * feed_width * 8 + 8));
    if (feed && fread(feed, 8, (size_t)(feed_scans * feed_width), f) != (size_t)(feed_scans * feed_width)) feed_scans = 0;
    fclose(f);
}

static double signal(uInt64 k, int c) {
    if (feed && feed_scans > 0 && c < feed_width) {
        uInt64 i = k < feed_scans ? k : feed_scans - 1;
        return feed[i * feed_width + c];
    }
    return 0.1 * (c + 1) + 0.01 * sin(2.0 * M_PI * (double)k / 1000.0);
}

static double shift_at(double dev);

static Task *task_of(TaskHandle h) {
    intptr_t i = (intptr_t)h - 1;
    if (i < 0 || i >= MAX_TASKS || !tasks[i].used) return NULL;
    return &tasks[i];
}

/* Device seconds since the first start, from host seconds. */
static double device_s(double host) {
    return (host - first_start) * speed();
}

EXPORT int32 CALL DAQmxCreateTask(const char taskName[], TaskHandle *taskHandle) {
    (void)taskName;
    for (int i = 0; i < MAX_TASKS; i++) {
        if (!tasks[i].used) {
            memset(&tasks[i], 0, sizeof tasks[i]);
            tasks[i].used = 1;
            *taskHandle = (TaskHandle)(intptr_t)(i + 1);
            return 0;
        }
    }
    set_error("Stand-in: too many tasks.");
    return -200000;
}

EXPORT int32 CALL DAQmxCreateAIVoltageChan(TaskHandle taskHandle, const char physicalChannel[],
                                           const char nameToAssignToChannel[], int32 terminalConfig,
                                           float64 minVal, float64 maxVal, int32 units,
                                           const char customScaleName[]) {
    (void)nameToAssignToChannel; (void)customScaleName;
    Task *t = task_of(taskHandle);
    if (!t) { set_error("Stand-in: invalid task."); return -200088; }
    if (units != 10348 || !(minVal < maxVal) ||
        (terminalConfig != 10106 && terminalConfig != 10083 && terminalConfig != 10078 && terminalConfig != 12529)) {
        set_error("Stand-in: invalid units, range or terminal configuration.");
        return -200077;
    }
    /* "Dev1/ai0:5" or "Dev1/ai0,Dev1/ai3" */
    char buf[512];
    snprintf(buf, sizeof buf, "%s", physicalChannel);
    for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        while (*tok == ' ') tok++;
        char *slash = strchr(tok, '/');
        int a, b;
        char dev[64];
        if (!slash || slash - tok >= 63) goto bad;
        memcpy(dev, tok, (size_t)(slash - tok));
        dev[slash - tok] = 0;
        int n = sscanf(slash + 1, "ai%d:%d", &a, &b);
        if (n == 1) b = a;
        else if (n != 2) goto bad;
        if (a < 0 || b < a || b >= N_AI) goto bad;
        if (t->device[0] && strcmp(t->device, dev) != 0) goto bad;
        snprintf(t->device, sizeof t->device, "%s", dev);
        for (int c = a; c <= b; c++) {
            if (t->nchan >= MAX_CHANS) goto bad;
            t->chan_index[t->nchan++] = c;
        }
        continue;
    bad:
        snprintf(last_error, sizeof last_error,
                 "Physical channel specified does not exist on this device.\nPhysical Channel Name: %s\n"
                 "Stand-in devices have ai0 to ai15.\nStatus Code: -200170", tok);
        return -200170;
    }
    return 0;
}

EXPORT int32 CALL DAQmxCfgSampClkTiming(TaskHandle taskHandle, const char source[], float64 rate,
                                        int32 activeEdge, int32 sampleMode, uInt64 sampsPerChan) {
    (void)source; (void)sampsPerChan;
    Task *t = task_of(taskHandle);
    if (!t) { set_error("Stand-in: invalid task."); return -200088; }
    if (activeEdge != 10280 || sampleMode != 10123 || !(rate > 0) || rate > 2e6) {
        set_error("Stand-in: only continuous sampling on the rising edge, up to 2 MS/s.");
        return -200077;
    }
    double div = floor(20e6 / rate + 0.5);
    t->rate = 20e6 / (div < 1 ? 1 : div);
    t->timed = 1;
    return 0;
}

EXPORT int32 CALL DAQmxCfgInputBuffer(TaskHandle taskHandle, uInt32 numSampsPerChan) {
    Task *t = task_of(taskHandle);
    if (!t) { set_error("Stand-in: invalid task."); return -200088; }
    t->bufsize = numSampsPerChan;
    return 0;
}

EXPORT int32 CALL DAQmxGetSampClkRate(TaskHandle taskHandle, float64 *data) {
    Task *t = task_of(taskHandle);
    if (!t || !t->timed) { set_error("Stand-in: no sample clock configured."); return -200088; }
    *data = t->rate;
    return 0;
}

EXPORT int32 CALL DAQmxStartTask(TaskHandle taskHandle) {
    Task *t = task_of(taskHandle);
    if (!t || !t->timed || t->nchan == 0) { set_error("Stand-in: task not configured."); return -200088; }
    const char *reserved = getenv("WTDAQ_STUB_RESERVED");
    int busy = reserved && strcmp(reserved, t->device) == 0;
    for (int i = 0; i < MAX_TASKS; i++)
        if (&tasks[i] != t && tasks[i].used && tasks[i].running && strcmp(tasks[i].device, t->device) == 0) busy = 1;
    if (busy) {
        snprintf(last_error, sizeof last_error,
                 "The specified resource is reserved. The operation could not be completed as specified.\n"
                 "Device: %s\nStatus Code: -50103", t->device);
        return -50103;
    }
    load_faults();
    load_feed();
    double now = now_s();
    if (first_start < 0) first_start = now;
    /* A restart continues the feed where the device clock is (time went on). */
    double dev = device_s(now);
    t->base = (uInt64)(fmax(0.0, dev - shift_at(dev)) * t->rate);
    t->t0 = now;
    t->read = 0;
    if (t->bufsize == 0) t->bufsize = (uInt64)(t->rate * 10.0);
    t->running = 1;
    return 0;
}

/* Device seconds the clock has stood still by device time `dev` (finished stalls are kept). */
static double shift_at(double dev) {
    double shift = stall_shift;
    for (int i = 0; i < nfaults; i++) {
        Fault *f = &faults[i];
        if (f->kind != 's' || f->done || dev < f->at) continue;
        if (dev < f->at + f->len) {
            shift += dev - f->at; /* the clock stands still */
        } else {
            f->done = 1;
            stall_shift += f->len;
            shift += f->len;
        }
    }
    return shift;
}

/* Scans the device has produced since this task started, at host time `host`. */
static uInt64 produced(Task *t, double host) {
    double dev = device_s(host);
    double scans = (dev - shift_at(dev)) * t->rate - (double)t->base;
    return scans > 0 ? (uInt64)scans : 0;
}

EXPORT int32 CALL DAQmxReadAnalogF64(TaskHandle taskHandle, int32 numSampsPerChan, float64 timeout,
                                     bool32 fillMode, float64 readArray[], uInt32 arraySizeInSamps,
                                     int32 *sampsPerChanRead, bool32 *reserved) {
    (void)reserved;
    if (sampsPerChanRead) *sampsPerChanRead = 0;
    Task *t = task_of(taskHandle);
    if (!t || !t->running) { set_error("Stand-in: the task is not running."); return -200983; }
    if (fillMode != 1) { set_error("Stand-in: only DAQmx_Val_GroupByScanNumber."); return -200077; }
    uInt64 want = numSampsPerChan < 0 ? 0 : (uInt64)numSampsPerChan;
    if ((uInt64)arraySizeInSamps < want * (uInt64)t->nchan) {
        set_error("Stand-in: the read array is too small.");
        return -200229;
    }
    double start = now_s();
    double dev_now = device_s(start);
    for (int i = 0; i < nfaults; i++) {
        Fault *f = &faults[i];
        if (f->done || dev_now < f->at) continue;
        if (f->kind == 'o') {
            f->done = 1;
            sleep_s(f->len / speed());
            snprintf(last_error, sizeof last_error,
                     "Attempted to read samples that are no longer available. The requested sample was "
                     "previously available, but has since been overwritten.\nIncreasing the buffer size or "
                     "reading the data more frequently might correct the problem.\nTask Name: _unnamedTask\n"
                     "Status Code: -200279");
            return -200279;
        }
        if (f->kind == 'e') {
            f->done = 1;
            snprintf(last_error, sizeof last_error, "Stand-in fault injected at %.3f s.\nStatus Code: %d",
                     f->at, f->code);
            if (f->code < 0) return f->code;
            /* a warning: the read goes on and the code is returned with the data */
            int32 w = f->code;
            int32 r = DAQmxReadAnalogF64(taskHandle, numSampsPerChan, timeout, fillMode, readArray,
                                         arraySizeInSamps, sampsPerChanRead, reserved);
            return r == 0 ? w : r;
        }
    }
    for (;;) {
        double host = now_s();
        uInt64 made = produced(t, host);
        uInt64 avail = made > t->read ? made - t->read : 0;
        if (avail > t->bufsize) {
            snprintf(last_error, sizeof last_error,
                     "Attempted to read samples that are no longer available. The requested sample was "
                     "previously available, but has since been overwritten.\nStatus Code: -200279");
            return -200279;
        }
        uInt64 n = want == 0 ? avail : (avail >= want ? want : 0);
        int timed_out = 0;
        if (want > 0 && avail < want) {
            double need = (double)(want - avail) / t->rate / speed();
            double left = timeout - (host - start);
            if (timeout >= 0 && left <= 0) { n = avail; timed_out = 1; }
            else { sleep_s(fmin(need, timeout >= 0 ? left : need) + 1e-4); continue; }
        }
        uInt64 k0 = t->base + t->read;
        for (uInt64 s = 0; s < n; s++)
            for (int c = 0; c < t->nchan; c++)
                readArray[s * t->nchan + c] = signal(k0 + s, t->chan_index[c]);
        t->read += n;
        if (sampsPerChanRead) *sampsPerChanRead = (int32)n;
        if (timed_out) {
            set_error("Some or all of the samples requested have not yet been acquired.\n"
                      "To wait for the samples to become available use a longer read timeout or read later "
                      "in your program.\nStatus Code: -200284");
            return -200284;
        }
        return 0;
    }
}

EXPORT int32 CALL DAQmxStopTask(TaskHandle taskHandle) {
    Task *t = task_of(taskHandle);
    if (!t) { set_error("Stand-in: invalid task."); return -200088; }
    t->running = 0;
    return 0;
}

EXPORT int32 CALL DAQmxClearTask(TaskHandle taskHandle) {
    Task *t = task_of(taskHandle);
    if (!t) { set_error("Stand-in: invalid task."); return -200088; }
    const char *report = getenv("WTDAQ_STUB_REPORT");
    if (report && t->timed) {
        FILE *f = fopen(report, "a");
        if (f) {
            fprintf(f, "scans %llu\n", (unsigned long long)t->read);
            fclose(f);
        }
    }
    t->used = 0;
    t->running = 0;
    return 0;
}

EXPORT int32 CALL DAQmxGetExtendedErrorInfo(char errorString[], uInt32 bufferSize) {
    if (bufferSize == 0) return (int32)strlen(last_error) + 1;
    snprintf(errorString, bufferSize, "%s", last_error);
    return 0;
}

EXPORT int32 CALL DAQmxGetErrorString(int32 errorCode, char errorString[], uInt32 bufferSize) {
    const char *s = "Stand-in: unknown status code.";
    switch (errorCode) {
    case -200279: s = "Attempted to read samples that are no longer available."; break;
    case -200284: s = "Some or all of the samples requested have not yet been acquired."; break;
    case -50103: s = "The specified resource is reserved."; break;
    case -200170: s = "Physical channel specified does not exist on this device."; break;
    default: if (errorCode > 0) s = "Stand-in warning."; break;
    }
    if (bufferSize == 0) return (int32)strlen(s) + 1;
    snprintf(errorString, bufferSize, "%s", s);
    return 0;
}
