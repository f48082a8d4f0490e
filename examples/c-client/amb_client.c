/*
 * amb_client.c - a reference AMB controller for amb-hil, written the way controller firmware
 * is written: plain C99, Linux SocketCAN headers only, every buffer static (no heap), one
 * loop that reads a frame, decodes it, runs a float PD per axis and answers.
 *
 * It is written from docs/interface.md (the interface control document) and
 * dbc/amb-hil-fd.dbc alone, not from the emulator's source: section numbers in the comments
 * (ICD §n) point at the rule of the document it follows. It speaks the CAN FD message set of
 * the RSM rig (hil/rsm.toml) at the rig's 5 kHz loop rate.
 *
 * Build:  cc -std=c99 -O2 -Wall -Wextra -Werror -o amb_client amb_client.c
 * Run:    ./amb_client vcan0 [--rate HZ] [--idle-exit-s S]
 *
 * At the end (SIGINT, SIGTERM, or no frame for the idle time after the first) it prints one
 * line of counters on stdout:
 *   amb_client: answered=N repeats=N rejected=N status=N rate_mismatch=N rearms=N
 *               state=S emulator_rate_hz=R emulator_interface_major=M
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>

/* ---- The message set (ICD §3, dbc/amb-hil-fd.dbc) ------------------------------------- */
#define ID_EMU_LOOP 0x100u       /* 32 bytes, emulator -> controller, every period */
#define ID_CTRL_LOOP 0x110u      /* 12 bytes, controller -> emulator, every period */
#define ID_EMU_STATUS 0x300u     /* 8 bytes, emulator -> controller, every 10 ms */
#define ID_DRIVE_CMD 0x310u      /* 8 bytes, controller -> emulator, every 10 ms */
#define ID_CTRL_HEARTBEAT 0x320u /* 8 bytes, controller -> emulator, every 10 ms */

#define LEN_EMU_LOOP 32
#define LEN_CTRL_LOOP 12
#define LEN_SLOW 8

/* Scalings (ICD §3): displacement 0.05 um per bit, currents 1 mA per bit. */
#define DISP_M_PER_BIT 5.0e-8
#define AMPS_PER_BIT 1.0e-3

/* CTRL_HEARTBEAT.State (ICD §3.5). */
enum ctrl_state { ST_INIT = 0, ST_LIFT_OFF = 1, ST_LEVITATING = 2, ST_LANDING = 3, ST_FAULT = 4 };
/* EMU_STATUS.SupervisorState (ICD §3.3). */
enum emu_state { EMU_WAITING = 0, EMU_ARMED = 1, EMU_TRIPPED = 2, EMU_REARMING = 3 };

/* ---- The controller design (ICD §7, the RSM rig's figures) ----------------------------- */
/* Per bearing: k_i = 300 N/A and k_s = 1.8e6 N/m at the 3 A bias. The PD makes the bearing a
 * spring k_t and a damper c: Kp = (k_s + k_t)/k_i, Kd = c/k_i, i_c = -(Kp x + Kd v).
 * k_t from the hold band (ICD section 7): the amplifier's 0.05 A dead space leaves an offset
 * x* = k_i D / k_t, at most 10 um; c is the rig's designed damping. */
#define BIAS_A 3.0
#define MAX_COIL_A 8.0
#define KI_N_PER_A 300.0
#define KS_N_PER_M 1.8e6
#define C_N_S_PER_M 10703.0
static const double KT_N_PER_M[2] = {1.5e6, 1.5e6}; /* upper, lower */
#define VELOCITY_CUTOFF_HZ 1000.0
#define LIFT_OFF_RAMP_S 0.5
#define DESIGN_RATE_HZ 5000.0

/* Axis order: upper x, upper y, lower x, lower y (the order of the DBC's signals). */
#define AXES 4

struct axis {
    double kp_a_per_m;
    double kd_a_s_per_m;
    double previous_m;
    double velocity_m_per_s;
    int primed;
};

/* Everything the loop uses lives here: no allocation after start. */
static struct axis axes[AXES];
static double alpha;       /* velocity low-pass coefficient, e^(-2 pi f_c T) */
static double rate_hz = DESIGN_RATE_HZ;
static uint32_t slow_every; /* steps per 10 ms */

static volatile sig_atomic_t stop_requested;

struct counters {
    unsigned long answered, repeats, rejected, status, rate_mismatch, rearms;
};
static struct counters n;

/* ---- CRC-8 SAE J1850 (ICD §5.2): poly 0x1D, init 0xFF, final XOR 0xFF ---------------- */
static uint8_t crc8_j1850(const uint8_t *d, size_t len)
{
    uint8_t crc = 0xFF;
    for (size_t i = 0; i < len; i++) {
        crc ^= d[i];
        for (int b = 0; b < 8; b++)
            crc = (uint8_t)((crc & 0x80) ? (crc << 1) ^ 0x1D : crc << 1);
    }
    return crc ^ 0xFF;
}

/* Intel (little-endian) byte order throughout (ICD §3). */
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | p[1] << 8); }
static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

/* A value in A to a signed 16-bit count of 1 mA, rounded and saturated. */
static int16_t amps_to_counts(double a)
{
    double c = floor(a / AMPS_PER_BIT + 0.5);
    if (c > 32767.0)
        c = 32767.0;
    if (c < -32768.0)
        c = -32768.0;
    return (int16_t)c;
}

/* ---- The controller's state ------------------------------------------------------------ */
static enum ctrl_state state = ST_INIT;
static uint32_t last_step;
static int have_step;
static uint32_t ramp_start_step;
static uint32_t next_slow_step;
static uint8_t ctrl_counter, drive_counter, heartbeat_counter;
static unsigned emulator_state = EMU_WAITING;
static unsigned emulator_rate_hz; /* 0 until the first EMU_STATUS page 1 */
static unsigned emulator_major;   /* 0 until the first EMU_STATUS page 4 */

/* The interface version this client is written for (ICD header, §10). */
#define INTERFACE_MAJOR 2u
static double bias_a[2];          /* upper, lower: the bias commanded now */

static int sock = -1;

static void send_fd(uint32_t id, const uint8_t *data, uint8_t len)
{
    struct canfd_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.len = len;
    f.flags = CANFD_BRS;
    memcpy(f.data, data, len);
    /* A full transmit queue is not fatal for a controller: the next period sends again. */
    (void)!write(sock, &f, CANFD_MTU);
}

/* Bias and speed (ICD §3.4): SpeedCmd 0 and DriveEnable 0 (the scenario drives the rotor). */
static void send_drive_cmd(void)
{
    uint8_t d[LEN_SLOW] = {0};
    uint32_t ub = (uint32_t)amps_to_counts(bias_a[0]) & 0x7FFF;
    uint32_t lb = (uint32_t)amps_to_counts(bias_a[1]) & 0x7FFF;
    uint64_t w = 0;
    w |= (uint64_t)0 << 0;  /* SpeedCmd, 0.05 Hz per bit */
    w |= (uint64_t)0 << 16; /* DriveEnable */
    w |= (uint64_t)ub << 17;
    w |= (uint64_t)lb << 32;
    w |= (uint64_t)drive_counter++ << 48;
    for (int i = 0; i < 7; i++)
        d[i] = (uint8_t)(w >> (8 * i));
    d[7] = crc8_j1850(d, 7);
    send_fd(ID_DRIVE_CMD, d, LEN_SLOW);
}

static void send_heartbeat(void)
{
    uint8_t d[LEN_SLOW] = {0};
    d[0] = (uint8_t)(state & 0x0F);
    d[1] = heartbeat_counter++;
    put_u16(&d[2], n.rate_mismatch ? 1u : 0u); /* FaultFlags, ours: bit0 rate mismatch */
    put_u16(&d[4], (uint16_t)floor(rate_hz + 0.5)); /* LoopRate: the rate we are built for */
    d[6] = (uint8_t)INTERFACE_MAJOR;                 /* InterfaceMajor: the ICD we follow */
    d[7] = crc8_j1850(d, 7);
    send_fd(ID_CTRL_HEARTBEAT, d, LEN_SLOW);
}

static void send_ctrl_loop(uint8_t echo, const double *ic_a)
{
    uint8_t d[LEN_CTRL_LOOP] = {0};
    d[0] = ctrl_counter++;
    d[1] = echo;
    for (int k = 0; k < AXES; k++)
        put_u16(&d[2 + 2 * k], (uint16_t)amps_to_counts(ic_a[k]));
    d[LEN_CTRL_LOOP - 1] = crc8_j1850(d, LEN_CTRL_LOOP - 1);
    send_fd(ID_CTRL_LOOP, d, LEN_CTRL_LOOP);
}

static void reset_axes(void)
{
    for (int k = 0; k < AXES; k++) {
        axes[k].previous_m = 0.0;
        axes[k].velocity_m_per_s = 0.0;
        axes[k].primed = 0;
    }
}

/* EMU_STATUS (ICD §3.3): the loop rate (page 1) and the interface version (page 4); the
 * supervisor's decision comes with every EMU_LOOP. */
static void on_status(const uint8_t *d)
{
    n.status++;
    unsigned page = d[0] & 0x0F;
    if (page == 4) {
        emulator_major = d[1];
        /* ICD §10: a client written for another major must not control this plant. */
        if (emulator_major != INTERFACE_MAJOR) {
            if (state != ST_FAULT)
                fprintf(stderr,
                        "amb_client: interface mismatch: the emulator speaks interface %u, "
                        "this controller is written for %u; not controlling\n",
                        emulator_major, INTERFACE_MAJOR);
            state = ST_FAULT;
        }
    } else if (page == 1) {
        emulator_rate_hz = get_u16(&d[1]);
        /* ICD §6.1: a controller designed for another rate must not control this plant. */
        if (fabs((double)emulator_rate_hz - rate_hz) > 0.5) {
            if (state != ST_FAULT)
                fprintf(stderr,
                        "amb_client: rate mismatch: the emulator runs at %u Hz, this "
                        "controller is designed for %.0f Hz; not controlling\n",
                        emulator_rate_hz, rate_hz);
            n.rate_mismatch++;
            state = ST_FAULT;
        }
    }
}

/* One EMU_LOOP frame: the control period (ICD §4.3). */
static void on_loop(const uint8_t *d)
{
    uint8_t counter = d[0];
    uint32_t step = get_u32(&d[1]);
    /* ICD §4.1: the first frame is re-sent, same step, until answered: answer it once. */
    if (have_step && step == last_step) {
        n.repeats++;
        return;
    }
    int first = !have_step;
    have_step = 1;
    last_step = step;
    /* ICD §3.1: the supervisor's decision, every period (the short `rearming` too). */
    emulator_state = d[28] & 0x0F;

    /* ICD §4.5 re-arm: the emulator's safe state sends us to init with no current; its
     * `armed` starts a new lift-off. */
    if (state != ST_FAULT) {
        if ((emulator_state == EMU_TRIPPED || emulator_state == EMU_REARMING) &&
            state != ST_INIT) {
            state = ST_INIT;
            n.rearms++;
        } else if (state == ST_INIT && (first || emulator_state == EMU_ARMED)) {
            state = ST_LIFT_OFF;
            ramp_start_step = step;
            reset_axes();
        }
    }

    /* Bias: a ramp from 0 to BIAS_A over LIFT_OFF_RAMP_S (ICD §4.2), then held. */
    double b = 0.0;
    if (state == ST_LIFT_OFF || state == ST_LEVITATING) {
        double t_s = (double)(step - ramp_start_step) / rate_hz;
        b = t_s >= LIFT_OFF_RAMP_S ? BIAS_A : BIAS_A * t_s / LIFT_OFF_RAMP_S;
        if (state == ST_LIFT_OFF && t_s >= LIFT_OFF_RAMP_S)
            state = ST_LEVITATING;
    }

    /* ICD §4.3: the slow frames (when due) go out before the loop command, so the bias they
     * carry is in force when the command is. The coils carry I_bias +- i_c, each within
     * 0 ... I_max (ICD §3.2): the current is limited by the bias the emulator has. */
    int slow_due = first || (int32_t)(step - next_slow_step) >= 0;
    if (slow_due) {
        next_slow_step = step + slow_every;
        bias_a[0] = bias_a[1] = b;
    }

    /* PD per axis on the sensor of its bearing (ICD §2): i_c = -(Kp x + Kd v). */
    double ic[AXES];
    for (int k = 0; k < AXES; k++) {
        double x = (int16_t)get_u16(&d[5 + 2 * k]) * DISP_M_PER_BIT;
        struct axis *a = &axes[k];
        if (!a->primed) {
            a->primed = 1;
            a->previous_m = x;
        }
        double raw = (x - a->previous_m) * rate_hz;
        a->previous_m = x;
        a->velocity_m_per_s = alpha * a->velocity_m_per_s + (1.0 - alpha) * raw;
        double i = -(a->kp_a_per_m * x + a->kd_a_s_per_m * a->velocity_m_per_s);
        double bias = bias_a[k / 2];
        double lim = bias < MAX_COIL_A - bias ? bias : MAX_COIL_A - bias;
        if (state != ST_LIFT_OFF && state != ST_LEVITATING)
            lim = 0.0;
        if (i > lim)
            i = lim;
        if (i < -lim)
            i = -lim;
        ic[k] = i;
    }
    if (slow_due) {
        send_drive_cmd();
        send_heartbeat();
    }
    send_ctrl_loop(counter, ic);
    n.answered++;
}

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static int open_socket(const char *iface)
{
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("amb_client: socket");
        return -1;
    }
    int on = 1;
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) < 0) {
        perror("amb_client: CAN_RAW_FD_FRAMES");
        return -1;
    }
    struct can_filter flt[2] = {
        {.can_id = ID_EMU_LOOP, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG},
        {.can_id = ID_EMU_STATUS, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG},
    };
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, flt, sizeof flt) < 0) {
        perror("amb_client: CAN_RAW_FILTER");
        return -1;
    }
    unsigned ifindex = if_nametoindex(iface);
    if (ifindex == 0) {
        fprintf(stderr, "amb_client: no CAN interface %s: %s\n", iface, strerror(errno));
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("amb_client: bind");
        return -1;
    }
    return s;
}

static double monotonic_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: amb_client IFACE [--rate HZ] [--idle-exit-s S]\n");
        return 2;
    }
    double idle_exit_s = 5.0;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--rate") == 0)
            rate_hz = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--idle-exit-s") == 0)
            idle_exit_s = atof(argv[i + 1]);
        else {
            fprintf(stderr, "amb_client: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    if (!(rate_hz >= 100.0 && rate_hz <= 50000.0)) {
        fprintf(stderr, "amb_client: --rate %g: not in 100 ... 50000 Hz\n", rate_hz);
        return 2;
    }

    /* Start-up: everything the loop needs is computed here, once. */
    alpha = exp(-2.0 * 3.14159265358979323846 * VELOCITY_CUTOFF_HZ / rate_hz);
    slow_every = (uint32_t)floor(rate_hz * 0.010 + 0.5);
    for (int k = 0; k < AXES; k++) {
        axes[k].kp_a_per_m = (KS_N_PER_M + KT_N_PER_M[k / 2]) / KI_N_PER_A;
        axes[k].kd_a_s_per_m = C_N_S_PER_M / KI_N_PER_A;
    }
    reset_axes();

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    sock = open_socket(argv[1]);
    if (sock < 0)
        return 1;
    fprintf(stderr, "amb_client: on %s at %.0f Hz, waiting for EMU_LOOP\n", argv[1], rate_hz);

    /* The one loop: wait for a frame, handle it, answer. */
    double last_rx_s = 0.0;
    while (!stop_requested) {
        struct pollfd p = {.fd = sock, .events = POLLIN};
        int r = poll(&p, 1, 100);
        if (r < 0 && errno != EINTR) {
            perror("amb_client: poll");
            break;
        }
        if (r <= 0) {
            if (have_step && monotonic_s() - last_rx_s > idle_exit_s)
                break;
            continue;
        }
        struct canfd_frame f;
        ssize_t got = read(sock, &f, sizeof f);
        if (got < 0) {
            if (errno == EINTR || errno == EAGAIN)
                continue;
            perror("amb_client: read");
            break;
        }
        last_rx_s = monotonic_s();
        /* ICD §5: the kind (FD), the length and the CRC of every frame, or it is rejected. */
        int fd = got == CANFD_MTU;
        uint32_t id = f.can_id & CAN_SFF_MASK;
        if (id == ID_EMU_LOOP && fd && f.len == LEN_EMU_LOOP &&
            crc8_j1850(f.data, LEN_EMU_LOOP - 1) == f.data[LEN_EMU_LOOP - 1]) {
            on_loop(f.data);
        } else if (id == ID_EMU_STATUS && fd && f.len == LEN_SLOW &&
                   crc8_j1850(f.data, LEN_SLOW - 1) == f.data[LEN_SLOW - 1]) {
            on_status(f.data);
        } else {
            n.rejected++;
        }
    }
    printf("amb_client: answered=%lu repeats=%lu rejected=%lu status=%lu rate_mismatch=%lu "
           "rearms=%lu state=%d emulator_rate_hz=%u emulator_interface_major=%u\n",
           n.answered, n.repeats, n.rejected, n.status, n.rate_mismatch, n.rearms, (int)state,
           emulator_rate_hz, emulator_major);
    fflush(stdout);
    close(sock);
    return 0;
}
