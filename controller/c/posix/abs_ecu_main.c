/*
 * abs_ecu_main.c - abs-ecu-c: the ECU node's C port (controller/c, abs_node_* of abs_hal.h) as a Linux
 * process on a SocketCAN interface, over the POSIX board (abs_hal_posix.h). C99 + POSIX.
 *
 *   abs-ecu-c -c vcan0                       real time: own 1 kHz schedule, absolute deadlines
 *   abs-ecu-c -c vcan0 --mode lockstep       one tick per complete sensor set, ECU time k*T
 *   abs-ecu-c -c vcan0 --target paper --road wet_asphalt
 *   abs-ecu-c --help
 *
 * Calibration, as abs-ecu's (controller/__main__.py, EcuConfig): --road auto|dry_asphalt|wet_asphalt|
 * wet_jennite (default auto: SIM_Control's road, dry asphalt until it arrives), --sensing auto|ideal|
 * realistic (default auto: SIM_Control's), --target adaptive|paper (default adaptive). The node follows
 * SIM_Control before the start (abs_node_select, the port of EcuConfig.params_for); with --target paper a
 * CUSTOM road from SIM_Control is refused as abs-ecu refuses it (CalibrationRefusedError): the safe state
 * is commanded, its message is the one error line on stderr, exit status 2.
 *
 * The two modes are those of abs-ecu (controller/runtime.py):
 *   realtime  t_k = t_0 + k*T on CLOCK_MONOTONIC, clock_nanosleep(TIMER_ABSTIME), SCHED_FIFO where
 *             permitted (mlockall too). Per cycle: the frames that arrived are handed to abs_node_can_rx
 *             (the receive "ISR"), then abs_node_tick(). A deadline miss is a cycle whose work ended after
 *             the next release; an overrun is a whole period skipped (the schedule then jumps by whole
 *             periods, keeping the phase: no burst of catch-up cycles). Lateness = wake-up time - release.
 *   lockstep  no timer: every frame is handed over as it arrives, stamped with the ECU time k*T (the HAL's
 *             virtual clock), and the arrival of the set's last frame (PIEZO_BrakePressure) runs tick k.
 *             Before the first set an ABS_Status heartbeat goes out every 10 ms so the plant sees the ECU;
 *             3 s without a frame after the first set: the safe state is commanded once.
 * SIGINT/SIGTERM: the current cycle ends, the safe state is commanded (ABS_PiezoCmd PASS_THROUGH, 0 V,
 * ABS_Status with the discharge request), the statistics are printed (a text line and a JSON line on
 * stdout, --stats PATH too) and the process exits 0. Bad arguments or an interface that cannot be opened:
 * one line on stderr, exit 2. A socket failure while running: safe state, exit 1.
 *
 * What the node needs beyond abs_hal.h's three entry points (the stopping tick, the heartbeat, the refused
 * count) is abs_node_board.h's, exported by the board node (abs_node_board.c, linked as a board links it);
 * the calibration table and the command line's choice are abs_ecu_node.h's.
 *
 * Not mirrored: abs-ecu's real-time phase lock onto the sensor set (--no-sync turns it off there). It needs
 * each PIEZO_BrakePressure's arrival time; this loop reads the socket once per tick (the receive "ISR" runs
 * in the tick's thread, abs_hal_posix.h), so the arrival is only known to within a period, and steering on
 * that would move the schedule by the drain's timing, not the sensor's. Doing it right means a wait in
 * poll() up to each deadline (the hybrid wait of controller/runtime.py) or kernel receive timestamps
 * (SO_TIMESTAMPING) on CLOCK_MONOTONIC; the loop free-runs on its own clock instead (docs/porting.md).
 */
#define _GNU_SOURCE 1

#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "abs_ecu_node.h"
#include "abs_hal.h"
#include "abs_hal_posix.h"
#include "abs_node_board.h"

#define PROG "abs-ecu-c"
#define PERIOD_NS ((uint64_t)ABS_HAL_TICK_PERIOD_US * 1000u)
#define HEARTBEAT_NS (10000000u)  /* lockstep, before the first set: ABS_Status every 10 ms */
#define STALL_NS (10000000u)      /* a cycle ending 10 ms or more after its deadline (runtime.STALL_MAX_S) */
#define HIST_BINS (20001u)        /* 1 us bins 0..20 ms; the last bin holds everything later */
#define SAFE_CYCLES_MAX (8u)      /* as EcuRuntime.send_safe */

#ifndef ABS_ECU_C_SOURCE_HASH
#define ABS_ECU_C_SOURCE_HASH "unknown"
#endif

typedef struct {
    const char *channel;
    int lockstep;
    double duration_s;     /* < 0: until a signal */
    double idle_s;         /* lockstep idle timeout */
    int rt_priority;       /* 0: do not ask for SCHED_FIFO */
    const char *stats_path;
    int quiet;
    int32_t road;          /* Road value, or ABS_ECU_NODE_AUTO */
    int32_t sensing;       /* 0 ideal, 1 realistic, or ABS_ECU_NODE_AUTO */
    uint8_t paper_target;  /* --target paper */
} options_t;

/* abs-ecu's --road / --sensing / --target choices (controller/__main__.py), value = the node's code */
typedef struct {
    const char *name;
    int32_t value;
} choice_t;
static const choice_t ROAD_CHOICES[] = {
    {"auto", ABS_ECU_NODE_AUTO}, {"dry_asphalt", 0}, {"wet_asphalt", 1}, {"wet_jennite", 2}, {NULL, 0},
};
static const choice_t SENSING_CHOICES[] = {
    {"auto", ABS_ECU_NODE_AUTO}, {"ideal", 0}, {"realistic", 1}, {NULL, 0},
};
static const choice_t TARGET_CHOICES[] = {{"adaptive", 0}, {"paper", 1}, {NULL, 0}};

typedef struct {
    uint32_t bins[HIST_BINS];
    uint64_t n;
    uint64_t max_ns;
} histogram_t;

/* Static: a few hundred KiB of counters, no heap (the process's memory is locked with mlockall). */
static histogram_t lateness_hist;
static histogram_t work_hist;

static struct {
    uint64_t cycles;
    uint64_t deadline_misses;
    uint64_t overruns;
    uint64_t stalls;
    uint64_t heartbeats;
    uint64_t safe_cycles;
    int refused;           /* the calibration was refused (paper target, CUSTOM road): exit 2 */
    int sched_fifo;
    char sched_note[96];
} run_stats;

static void hist_add(histogram_t *h, uint64_t ns)
{
    uint64_t us = ns / 1000u;
    h->bins[us < HIST_BINS - 1u ? us : HIST_BINS - 1u]++;
    h->n++;
    if (ns > h->max_ns) {
        h->max_ns = ns;
    }
}

/* The q-quantile in us (upper edge of its 1 us bin, the max itself in the last bin). */
static double hist_quantile_us(const histogram_t *h, double q)
{
    uint64_t rank, seen = 0;
    uint32_t i;
    if (h->n == 0u) {
        return 0.0;
    }
    rank = (uint64_t)ceil(q * (double)h->n);
    if (rank < 1u) {
        rank = 1u;
    }
    for (i = 0u; i < HIST_BINS; i++) {
        seen += h->bins[i];
        if (seen >= rank) {
            double edge = (double)(i + 1u);
            double max_us = (double)h->max_ns / 1000.0;
            return (i == HIST_BINS - 1u || edge > max_us) ? max_us : edge;
        }
    }
    return (double)h->max_ns / 1000.0;
}

/* --help: one row per option (an empty option continues the row above) */
static const struct {
    const char *option;
    const char *help;
} HELP_ROWS[] = {
    {"-h, --help", "show this help and exit"},
    {"-i, --interface socketcan", "the only bus type (accepted for abs-ecu's command line)"},
    {"-c, --channel CHANNEL", "SocketCAN interface (default vcan0)"},
    {"--mode {realtime,lockstep}", "realtime: own 1 kHz schedule on absolute deadlines; lockstep: one"},
    {"", "step per received sensor set, ECU time k*T (default realtime)"},
    {"--duration S", "stop after S seconds (default: until SIGINT/SIGTERM)"},
    {"--idle S", "lockstep: command the safe state after S s without a frame (default 3)"},
    {"--rt-priority N", "realtime: SCHED_FIFO priority 1..99 and mlockall where permitted (default"},
    {"", "80; without CAP_SYS_NICE the default scheduler, said at start-up)"},
    {"--no-rt", "do not ask for SCHED_FIFO"},
    {"--road {auto,dry_asphalt,", "road calibration (default auto: from the SIM_Control frame, else"},
    {"  wet_asphalt,wet_jennite}", "dry_asphalt)"},
    {"--sensing {auto,ideal,", "ideal = use SIM_Truth* frames (default auto: from"},
    {"  realistic}", "SIM_Control)"},
    {"--target {adaptive,paper}", "slip target: adaptive (default) estimates the friction peak per wheel;"},
    {"", "paper uses the road calibration's target slip and refuses a custom road"},
    {"--stats PATH", "also write the exit statistics as JSON to PATH (alias --stats-json)"},
    {"--quiet", "no start-up line (the statistics are still printed at exit)"},
    {"--version", "print the source hash of this build and exit"},
};

static void usage(FILE *out)
{
    size_t i;
    fprintf(out, "usage: " PROG " [-h] [-i socketcan] [-c CHANNEL] [--mode {realtime,lockstep}] [--duration S]\n"
                 "                 [--idle S] [--rt-priority N | --no-rt] [--road ROAD] [--sensing SENSING]\n"
                 "                 [--target {adaptive,paper}] [--stats PATH] [--quiet] [--version]\n\n"
                 "The ABS ECU node in C (controller/c) on a Linux SocketCAN interface, 1 kHz.\n\noptions:\n");
    for (i = 0u; i < sizeof HELP_ROWS / sizeof HELP_ROWS[0]; i++) {
        fprintf(out, "  %-28s %s\n", HELP_ROWS[i].option, HELP_ROWS[i].help);
    }
    fprintf(out, "\nAt exit (SIGINT/SIGTERM, --duration) the safe state is commanded: ABS_PiezoCmd PASS_THROUGH\n"
                 "at 0 V and ABS_Status with the discharge request. Statistics: a text line and a JSON line\n"
                 "(\"" PROG " stats: {...}\") on stdout. Exit status 0; 2 for bad arguments, an interface that\n"
                 "cannot be opened or a refused calibration (--target paper on a custom road); 1 for a socket\n"
                 "failure while running.\n");
}

static int bad_usage(const char *fmt, const char *arg)
{
    fprintf(stderr, PROG ": error: ");
    fprintf(stderr, fmt, arg);
    fprintf(stderr, " (see " PROG " --help)\n");
    return 2;
}

static int parse_seconds(const char *text, double lo, double *out)
{
    char *end = NULL;
    double v;
    errno = 0;
    v = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0' || !(v > lo) || !isfinite(v)) {
        return -1;
    }
    *out = v;
    return 0;
}

/* name's value in a NULL-terminated choice table into *value: 0, or -1 when it is not a choice. */
static int parse_choice(const choice_t *choices, const char *name, int32_t *value)
{
    size_t i;
    for (i = 0u; choices[i].name != NULL; i++) {
        if (strcmp(choices[i].name, name) == 0) {
            *value = choices[i].value;
            return 0;
        }
    }
    return -1;
}

/* A value that is not a choice: one line as argparse words it ("invalid choice: 'x' (choose from ...)"). */
static int bad_choice(const char *option, const choice_t *choices, const char *got)
{
    char names[96];
    size_t i, used = 0u;
    names[0] = '\0';
    for (i = 0u; choices[i].name != NULL && used < sizeof names; i++) {
        int n = snprintf(names + used, sizeof names - used, "%s'%s'", i ? ", " : "", choices[i].name);
        used += n > 0 ? (size_t)n : 0u;
    }
    fprintf(stderr, PROG ": error: argument %s: invalid choice: '%s' (choose from %s) (see " PROG " --help)\n",
            option, got, names);
    return 2;
}

/* The choice's name for value (the start-up line). */
static const char *choice_name(const choice_t *choices, int32_t value)
{
    size_t i;
    for (i = 0u; choices[i].name != NULL; i++) {
        if (choices[i].value == value) {
            return choices[i].name;
        }
    }
    return "?";
}

static int parse_args(int argc, char **argv, options_t *o)
{
    enum { OPT_MODE = 256, OPT_DURATION, OPT_IDLE, OPT_RT, OPT_NO_RT, OPT_STATS, OPT_QUIET, OPT_VERSION,
           OPT_ROAD, OPT_SENSING, OPT_TARGET };
    static const struct option longopts[] = {
        {"help", no_argument, NULL, 'h'},
        {"interface", required_argument, NULL, 'i'},
        {"channel", required_argument, NULL, 'c'},
        {"mode", required_argument, NULL, OPT_MODE},
        {"duration", required_argument, NULL, OPT_DURATION},
        {"idle", required_argument, NULL, OPT_IDLE},
        {"rt-priority", required_argument, NULL, OPT_RT},
        {"no-rt", no_argument, NULL, OPT_NO_RT},
        {"stats", required_argument, NULL, OPT_STATS},
        {"stats-json", required_argument, NULL, OPT_STATS},
        {"quiet", no_argument, NULL, OPT_QUIET},
        {"version", no_argument, NULL, OPT_VERSION},
        {"road", required_argument, NULL, OPT_ROAD},
        {"sensing", required_argument, NULL, OPT_SENSING},
        {"target", required_argument, NULL, OPT_TARGET},
        {NULL, 0, NULL, 0},
    };
    int c;
    o->channel = "vcan0";
    o->lockstep = 0;
    o->duration_s = -1.0;
    o->idle_s = 3.0;
    o->rt_priority = 80;
    o->stats_path = NULL;
    o->quiet = 0;
    o->road = ABS_ECU_NODE_AUTO;
    o->sensing = ABS_ECU_NODE_AUTO;
    o->paper_target = 0u;
    opterr = 0; /* our own one-line messages */
    while ((c = getopt_long(argc, argv, ":hi:c:", longopts, NULL)) != -1) {
        char *end = NULL;
        long n;
        switch (c) {
        case 'h':
            usage(stdout);
            return 1;
        case OPT_VERSION:
            printf(PROG " source %s\n", ABS_ECU_C_SOURCE_HASH);
            return 1;
        case 'i':
            if (strcmp(optarg, "socketcan") != 0) {
                return -bad_usage("argument -i/--interface: only 'socketcan' is supported, got '%s'", optarg);
            }
            break;
        case 'c':
            if (optarg[0] == '\0' || strlen(optarg) >= 16u) {
                return -bad_usage("argument -c/--channel: not an interface name: '%s'", optarg);
            }
            o->channel = optarg;
            break;
        case OPT_MODE:
            if (strcmp(optarg, "lockstep") == 0) {
                o->lockstep = 1;
            } else if (strcmp(optarg, "realtime") == 0) {
                o->lockstep = 0;
            } else {
                return -bad_usage("argument --mode: invalid choice '%s' (realtime or lockstep)", optarg);
            }
            break;
        case OPT_DURATION:
            if (parse_seconds(optarg, 0.0, &o->duration_s) != 0) {
                return -bad_usage("argument --duration: expected seconds > 0, got '%s'", optarg);
            }
            break;
        case OPT_IDLE:
            if (parse_seconds(optarg, 0.0, &o->idle_s) != 0) {
                return -bad_usage("argument --idle: expected seconds > 0, got '%s'", optarg);
            }
            break;
        case OPT_RT:
            errno = 0;
            n = strtol(optarg, &end, 10);
            if (errno != 0 || end == optarg || *end != '\0' || n < 1 || n > 99) {
                return -bad_usage("argument --rt-priority: expected an integer 1..99, got '%s'", optarg);
            }
            o->rt_priority = (int)n;
            break;
        case OPT_NO_RT:
            o->rt_priority = 0;
            break;
        case OPT_STATS:
            o->stats_path = optarg;
            break;
        case OPT_QUIET:
            o->quiet = 1;
            break;
        case OPT_ROAD:
            if (parse_choice(ROAD_CHOICES, optarg, &o->road) != 0) {
                return -bad_choice("--road", ROAD_CHOICES, optarg);
            }
            break;
        case OPT_SENSING:
            if (parse_choice(SENSING_CHOICES, optarg, &o->sensing) != 0) {
                return -bad_choice("--sensing", SENSING_CHOICES, optarg);
            }
            break;
        case OPT_TARGET: {
            int32_t paper = 0;
            if (parse_choice(TARGET_CHOICES, optarg, &paper) != 0) {
                return -bad_choice("--target", TARGET_CHOICES, optarg);
            }
            o->paper_target = (uint8_t)paper;
            break;
        }
        case ':':
            return -bad_usage("option %s needs an argument", argv[optind - 1]);
        default:
            return -bad_usage("unrecognized argument '%s'", argv[optind - 1]);
        }
    }
    if (optind < argc) {
        return -bad_usage("unrecognized argument '%s'", argv[optind]);
    }
    return 0;
}

/* ------------------------------------------------------------------------------ safe state */

/* The node's safe-state cycles (PASS_THROUGH, discharge request, voltage slewed to 0 V), then the HAL's
 * outputs. Called once at the end of every run, whatever ended it. */
static uint32_t command_safe_state(uint32_t t_us, int lockstep)
{
    uint32_t k = 0u;
    while (k < SAFE_CYCLES_MAX) {
        bool zero;
        if (lockstep) {
            abs_hal_posix_set_virtual_time_us(t_us + k * ABS_HAL_TICK_PERIOD_US);
        }
        zero = abs_node_board_stop_tick();
        k++;
        if (zero && k >= 2u) { /* 0 V sent, then once more for a lossy bus */
            break;
        }
    }
    run_stats.safe_cycles += k;
    abs_hal_piezo_safe_state();
    return k; /* cycles the node ran */
}

/* ---------------------------------------------------------------------------------- loops */

static int run_realtime(const options_t *o)
{
    uint64_t release = abs_hal_posix_now_ns();
    uint64_t end = o->duration_s > 0.0 ? release + (uint64_t)(o->duration_s * 1e9) : UINT64_MAX;
    int rc = 0;
    while (!abs_hal_posix_stop_requested()) {
        uint64_t start = abs_hal_posix_now_ns();
        uint64_t done, next = release + PERIOD_NS;
        int got;
        hist_add(&lateness_hist, start > release ? start - release : 0u);
        got = abs_hal_posix_drain(abs_node_can_rx);
        if (got < 0) {
            fprintf(stderr, PROG ": error: reading %s: %s\n", o->channel, strerror(-got));
            rc = 1;
            break;
        }
        abs_node_tick();
        run_stats.cycles++;
        if (abs_node_board_refused() != 0u) { /* CalibrationRefusedError: safe state, then exit 2 */
            run_stats.refused = 1;
            break;
        }
        done = abs_hal_posix_now_ns();
        hist_add(&work_hist, done - start);
        if (done > next) {
            uint64_t late = done - next;
            uint64_t skipped = late / PERIOD_NS; /* whole periods lost: jump, keep the phase */
            run_stats.deadline_misses++;
            if (late >= STALL_NS) {
                run_stats.stalls++;
            }
            run_stats.overruns += skipped;
            next += (skipped + 1u) * PERIOD_NS;
        }
        release = next;
        if (release >= end) {
            break;
        }
        got = abs_hal_posix_sleep_until(release);
        if (got != 0 && got != EINTR) {
            fprintf(stderr, PROG ": error: %s\n", abs_hal_posix_error());
            rc = 1;
            break;
        }
    }
    command_safe_state(abs_hal_time_us(), 0);
    return rc;
}

static int run_lockstep(const options_t *o)
{
    const uint32_t trigger_id = abs_ecu_node_set_trigger_id();
    uint64_t wall0 = abs_hal_posix_now_ns();
    uint64_t end = o->duration_s > 0.0 ? wall0 + (uint64_t)(o->duration_s * 1e9) : UINT64_MAX;
    uint64_t idle_ns = (uint64_t)(o->idle_s * 1e9);
    uint64_t last_rx = wall0;
    uint64_t last_hb = wall0 - HEARTBEAT_NS;
    uint32_t k = 0u; /* sets stepped: ECU time k*T */
    int idle_safe_sent = 0, rc = 0;
    while (!abs_hal_posix_stop_requested()) {
        uint64_t wall = abs_hal_posix_now_ns();
        abs_can_frame_t f;
        int got;
        if (wall >= end) {
            break;
        }
        got = abs_hal_posix_read(&f);
        if (got < 0) {
            fprintf(stderr, PROG ": error: reading %s: %s\n", o->channel, strerror(-got));
            rc = 1;
            break;
        }
        if (got == 0) {
            if (k == 0u && wall - last_hb >= HEARTBEAT_NS) {
                abs_node_board_heartbeat();
                run_stats.heartbeats++;
                last_hb = wall;
            } else if (k > 0u && !idle_safe_sent && wall - last_rx > idle_ns) {
                /* the plant went silent: defined state without waiting for a signal */
                k += command_safe_state(k * ABS_HAL_TICK_PERIOD_US, 1); /* each was a node cycle */
                abs_hal_posix_set_virtual_time_us(k * ABS_HAL_TICK_PERIOD_US);
                idle_safe_sent = 1;
            }
            got = abs_hal_posix_wait_readable(5);
            if (got < 0) {
                fprintf(stderr, PROG ": error: waiting on %s: %s\n", o->channel, strerror(-got));
                rc = 1;
                break;
            }
            continue;
        }
        last_rx = wall;
        (void)abs_node_can_rx(&f);
        if (f.id == trigger_id) {
            idle_safe_sent = 0;
            abs_node_tick();
            k++;
            run_stats.cycles++;
            abs_hal_posix_set_virtual_time_us(k * ABS_HAL_TICK_PERIOD_US);
            if (abs_node_board_refused() != 0u) { /* CalibrationRefusedError: safe state, then exit 2 */
                run_stats.refused = 1;
                break;
            }
        }
    }
    command_safe_state(k * ABS_HAL_TICK_PERIOD_US, 1);
    return rc;
}

/* ------------------------------------------------------------------------------ statistics */

static int write_stats(FILE *out, const options_t *o)
{
    abs_hal_posix_counters_t c;
    abs_hal_can_status_t can;
    abs_hal_posix_counters(&c);
    abs_hal_can_status(&can);
    return fprintf(out,
                   "{\"program\": \"" PROG "\", \"mode\": \"%s\", \"channel\": \"%s\", \"period_us\": %u, "
                   "\"cycles\": %" PRIu64 ", \"deadline_misses\": %" PRIu64 ", \"overruns\": %" PRIu64
                   ", \"stalls\": %" PRIu64 ", "
                   "\"lateness_p50_us\": %.1f, \"lateness_p99_us\": %.1f, \"lateness_max_us\": %.1f, "
                   "\"work_p50_us\": %.1f, \"work_p99_us\": %.1f, \"work_max_us\": %.1f, "
                   "\"frames_rx\": %" PRIu32 ", \"frames_tx\": %" PRIu32 ", \"tx_refused\": %" PRIu32
                   ", \"error_frames\": %" PRIu32 ", \"can_state\": %d, \"heartbeats\": %" PRIu64
                   ", \"safe_cycles\": %" PRIu64 ", \"sched_fifo\": %s, \"source_hash\": \"%s\"}\n",
                   o->lockstep ? "lockstep" : "realtime", o->channel, ABS_HAL_TICK_PERIOD_US,
                   run_stats.cycles, run_stats.deadline_misses, run_stats.overruns, run_stats.stalls,
                   hist_quantile_us(&lateness_hist, 0.50), hist_quantile_us(&lateness_hist, 0.99),
                   (double)lateness_hist.max_ns / 1000.0, hist_quantile_us(&work_hist, 0.50),
                   hist_quantile_us(&work_hist, 0.99), (double)work_hist.max_ns / 1000.0, c.frames_rx,
                   c.frames_tx, c.tx_refused, c.error_frames, (int)can.state, run_stats.heartbeats,
                   run_stats.safe_cycles, run_stats.sched_fifo ? "true" : "false", ABS_ECU_C_SOURCE_HASH);
}

int main(int argc, char **argv)
{
    FILE *stats_file = NULL;
    options_t o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0) {
        return rc > 0 ? 0 : 2;
    }
    if (abs_hal_posix_install_signals() != 0) {
        fprintf(stderr, PROG ": error: %s\n", abs_hal_posix_error());
        return 1;
    }
    if (o.stats_path != NULL) {
        stats_file = fopen(o.stats_path, "w"); /* opened now: a bad path is an argument error, not a loss */
        if (stats_file == NULL) {
            fprintf(stderr, PROG ": error: argument --stats: cannot write '%s': %s\n", o.stats_path,
                    strerror(errno));
            return 2;
        }
    }
    if (abs_hal_posix_open(o.channel) != 0) {
        fprintf(stderr, PROG ": error: cannot open CAN interface '%s': %s\n", o.channel,
                abs_hal_posix_error());
        return 2;
    }
    if (!o.lockstep && o.rt_priority > 0) {
        if (abs_hal_posix_realtime(o.rt_priority) == 0) {
            run_stats.sched_fifo = 1;
            (void)snprintf(run_stats.sched_note, sizeof run_stats.sched_note, "SCHED_FIFO %d",
                           o.rt_priority);
        } else {
            (void)snprintf(run_stats.sched_note, sizeof run_stats.sched_note, "default scheduler (%s)",
                           abs_hal_posix_error());
        }
    } else {
        (void)snprintf(run_stats.sched_note, sizeof run_stats.sched_note, "default scheduler");
    }
    if (o.lockstep) {
        abs_hal_posix_use_virtual_clock(true); /* ECU time k*T from the node's start */
        abs_hal_posix_set_virtual_time_us(0u);
    }
    if (abs_ecu_node_init(o.road, o.sensing, o.paper_target) != 0) { /* the choices were checked above */
        fprintf(stderr, PROG ": error: the node refused its configuration\n");
        abs_hal_posix_close();
        return 1;
    }
    if (!o.quiet) {
        printf(PROG ": %s on %s, period %u us, %s, road %s, sensing %s, target %s\n",
               o.lockstep ? "lockstep" : "realtime", o.channel, ABS_HAL_TICK_PERIOD_US, run_stats.sched_note,
               choice_name(ROAD_CHOICES, o.road), choice_name(SENSING_CHOICES, o.sensing),
               choice_name(TARGET_CHOICES, (int32_t)o.paper_target));
        (void)fflush(stdout);
    }
    rc = o.lockstep ? run_lockstep(&o) : run_realtime(&o);
    abs_hal_posix_close();
    if (run_stats.refused) {
        /* as abs-ecu: the loop has commanded the safe state; the refusal is the one error line, exit 2 */
        if (stats_file != NULL) {
            (void)fclose(stats_file);
            (void)remove(o.stats_path); /* abs-ecu writes no statistics either */
        }
        fprintf(stderr, PROG ": error: %s\n", ABS_ECU_NODE_CALIBRATION_REFUSED);
        return 2;
    }
    printf(PROG ": stopped, safe state commanded; cycles=%" PRIu64 " deadline_misses=%" PRIu64
           " overruns=%" PRIu64 " lateness_max_us=%.1f\n",
           run_stats.cycles, run_stats.deadline_misses, run_stats.overruns,
           (double)lateness_hist.max_ns / 1000.0);
    printf(PROG " stats: ");
    (void)write_stats(stdout, &o);
    (void)fflush(stdout);
    if (stats_file != NULL) {
        if (write_stats(stats_file, &o) < 0 || fclose(stats_file) != 0) {
            fprintf(stderr, PROG ": error: cannot write --stats %s: %s\n", o.stats_path, strerror(errno));
            return rc != 0 ? rc : 1;
        }
    }
    return rc;
}
