/* facecast.h: the Facecast C API (libfacecast.so.1), plain C99.
 *
 * Join a Facecast session with a connect token, publish your face frames, and receive the roster
 * and every other member's frames, jitter-buffered and interpolated. It wraps the C++ client
 * library (client/README.md) for engines and languages that speak C: Unity (P/Invoke), Unreal,
 * Godot, Python (ctypes, client/python/), anything with a C FFI.
 *
 *   facecast_client* c = NULL;
 *   if (facecast_connect_file("me.token", NULL, &c) != FACECAST_OK) {
 *     fprintf(stderr, "%s\n", facecast_last_error());
 *   }
 *   facecast_frame f;
 *   facecast_frame_init(&f);
 *   f.weights[FACECAST_CHANNEL_JAW_OPEN] = 0.5f;
 *   facecast_publish(c, &f);                      capture side, at its frame rate
 *   facecast_event e;
 *   while (facecast_poll_event(c, &e) == FACECAST_OK) { ... }   roster: joined, left, ...
 *   facecast_sample(c, id, facecast_now_us(), &f, NULL);         viewer, once per rendered frame
 *   facecast_disconnect(c);
 *
 * ERRORS. Every function returns a facecast_status (FACECAST_OK = 0; errors are negative, and
 * FACECAST_EMPTY = 1 means "nothing to return", which is not an error), except
 * facecast_last_error(), facecast_status_name(), facecast_now_us() and the name look-ups, which
 * return what their names say. When a call fails, facecast_last_error() on the same thread says
 * why in words (the file, the field, what was expected). No C++ exception ever leaves the library:
 * every entry point catches everything and turns it into FACECAST_ERR_OUT_OF_MEMORY or
 * FACECAST_ERR_INTERNAL.
 *
 * THREADS. The library runs one background thread per handle that owns its UDP socket (handshake,
 * keepalives, reconnects, receiving into the jitter buffers). Every function taking a handle may
 * be called from any thread, concurrently with the others on the same handle, EXCEPT
 * facecast_disconnect(), which must be the last call on a handle and must not run while another
 * thread still uses it. facecast_last_error() is per thread.
 *
 * CALLBACKS. facecast_set_event_callback() and facecast_set_frame_callback() register functions
 * that facecast_dispatch() calls: on the thread that calls facecast_dispatch(), or, when
 * facecast_options.dispatch_hz > 0, on one library thread per handle that calls it that often.
 * A callback must return quickly, must not call facecast_dispatch(), facecast_set_*_callback() or
 * facecast_disconnect() on its own handle (they return FACECAST_ERR_BUSY), and must not let a C++
 * exception or a longjmp escape. It may call facecast_publish(), facecast_sample(),
 * facecast_get_stats(), facecast_roster() and friends. The pointers it receives are valid only
 * during the call.
 *
 * LIFETIME. A handle lives from a successful facecast_connect_*() to facecast_disconnect(), which
 * says goodbye to the server, stops the threads (a dispatch callback running on the library
 * thread finishes first) and frees it. Strings returned by the library are static, except
 * facecast_last_error()'s, which stays valid until the next failing call on that thread.
 *
 * MEMORY. facecast_publish(), facecast_sample(), facecast_poll_event(), facecast_get_member_stats()
 * and facecast_dispatch() allocate nothing (tested with a counting allocator, tests/capi/;
 * dispatch's roster storage holds 64 members and grows once if a session is larger), failing
 * calls included. facecast_roster() copies the roster (one allocation). Strings given in
 * facecast_options are copied by facecast_connect_*().
 *
 * TIME. facecast_now_us() is the library's monotonic clock in microseconds: the clock of
 * capture_time_us in frames you publish and receive, of sampling and of events. Received frames'
 * capture times are converted to your clock, so facecast_now_us() - frame.capture_time_us of a
 * sampled frame is the capture-to-display latency, across machines too.
 *
 * VERSIONING. The SONAME is libfacecast.so.<major>; within a major version functions and types
 * are only added and no layout changes, except that facecast_options may grow at its end (it
 * carries its size for that). The frame layout is that of
 * schema facecast.face28 version 1 (28 channels in the order below); a later schema gets new
 * functions beside these.
 */
#ifndef FACECAST_FACECAST_H_
#define FACECAST_FACECAST_H_

#include <stddef.h>
#include <stdint.h>

#if defined(FACECAST_BUILDING_LIBRARY) && defined(__GNUC__)
#define FACECAST_API __attribute__((visibility("default")))
#else
#define FACECAST_API
#endif

#ifdef __cplusplus
#define FACECAST_NOEXCEPT noexcept
extern "C" {
#else
#define FACECAST_NOEXCEPT
#endif

/* NOLINTBEGIN(readability-identifier-naming): C names, snake_case like every C library's. */

#define FACECAST_VERSION_MAJOR 1
#define FACECAST_VERSION_MINOR 0
#define FACECAST_VERSION_PATCH 0

/* The channel schema of the frames (shared/include/facecast/shared/channels.h). */
#define FACECAST_SCHEMA_ID 1
#define FACECAST_SCHEMA_VERSION 1
#define FACECAST_CHANNEL_COUNT 28
#define FACECAST_UPPER_CHANNEL_COUNT 8 /* [0, 8) upper face (strain gauges), [8, 28) lower */

/* Channel indices (ARKit names; facecast_channel_name() gives the spelling). */
enum {
  FACECAST_CHANNEL_BROW_INNER_UP = 0,
  FACECAST_CHANNEL_BROW_DOWN_LEFT = 1,
  FACECAST_CHANNEL_BROW_DOWN_RIGHT = 2,
  FACECAST_CHANNEL_BROW_OUTER_UP_LEFT = 3,
  FACECAST_CHANNEL_BROW_OUTER_UP_RIGHT = 4,
  FACECAST_CHANNEL_CHEEK_SQUINT_LEFT = 5,
  FACECAST_CHANNEL_CHEEK_SQUINT_RIGHT = 6,
  FACECAST_CHANNEL_CHEEK_PUFF = 7,
  FACECAST_CHANNEL_JAW_OPEN = 8,
  FACECAST_CHANNEL_MOUTH_CLOSE = 9,
  FACECAST_CHANNEL_MOUTH_FUNNEL = 10,
  FACECAST_CHANNEL_MOUTH_PUCKER = 11,
  FACECAST_CHANNEL_MOUTH_LEFT = 12,
  FACECAST_CHANNEL_MOUTH_RIGHT = 13,
  FACECAST_CHANNEL_MOUTH_SMILE_LEFT = 14,
  FACECAST_CHANNEL_MOUTH_SMILE_RIGHT = 15,
  FACECAST_CHANNEL_MOUTH_FROWN_LEFT = 16,
  FACECAST_CHANNEL_MOUTH_FROWN_RIGHT = 17,
  FACECAST_CHANNEL_MOUTH_STRETCH_LEFT = 18,
  FACECAST_CHANNEL_MOUTH_STRETCH_RIGHT = 19,
  FACECAST_CHANNEL_MOUTH_UPPER_UP_LEFT = 20,
  FACECAST_CHANNEL_MOUTH_UPPER_UP_RIGHT = 21,
  FACECAST_CHANNEL_MOUTH_LOWER_DOWN_LEFT = 22,
  FACECAST_CHANNEL_MOUTH_LOWER_DOWN_RIGHT = 23,
  FACECAST_CHANNEL_MOUTH_PRESS_LEFT = 24,
  FACECAST_CHANNEL_MOUTH_PRESS_RIGHT = 25,
  FACECAST_CHANNEL_MOUTH_ROLL_LOWER = 26,
  FACECAST_CHANNEL_MOUTH_ROLL_UPPER = 27
};

typedef enum facecast_status {
  FACECAST_OK = 0,
  FACECAST_EMPTY = 1,                 /* Nothing to return (no pending event). Not an error. */
  FACECAST_ERR_INVALID_ARGUMENT = -1, /* A NULL pointer, a bad size or value. */
  FACECAST_ERR_TOKEN = -2,            /* The token file or bytes cannot be read or are invalid. */
  FACECAST_ERR_NOT_CONNECTED = -3,    /* Not (yet, or no longer) connected: try again later. */
  FACECAST_ERR_ROLE = -4,             /* Publishing with a subscribe-only token. */
  FACECAST_ERR_NOT_FOUND = -5,        /* That participant is not in the roster, or sent nothing. */
  FACECAST_ERR_NETWORK = -6,          /* The socket could not be created or bound. */
  FACECAST_ERR_BUSY = -7,             /* Not allowed from inside a callback (see CALLBACKS). */
  FACECAST_ERR_OUT_OF_MEMORY = -8,
  FACECAST_ERR_INTERNAL = -9 /* A bug in libfacecast; facecast_last_error() says where. */
} facecast_status;

/* Frame flags (facecast_frame.flags), as on the wire (shared/PROTOCOL.md). A receiver treats a
 * channel group whose "lost" bit is set as unknown (hold or fade), not as zero. */
enum {
  FACECAST_FLAG_UPPER_FACE_NO_CONTACT = 1 << 0, /* Strain gauges not touching the face. */
  FACECAST_FLAG_LOWER_FACE_LOST = 1 << 1,       /* RGB-D mouth tracking lost. */
  FACECAST_FLAG_HEAD_POSE_LOST = 1 << 2,        /* Head pose not tracked: keep the last one. */
  FACECAST_FLAG_CALIBRATING = 1 << 3,           /* The per-wearing calibration is running. */
  FACECAST_FLAG_SIMULATED = 1 << 4,             /* Produced by a simulator, not by hardware. */
  FACECAST_FLAG_LIPS_NOT_FOUND = 1 << 5         /* Lip features not found: depth alone. */
};

enum { FACECAST_ROLE_PUBLISH = 1, FACECAST_ROLE_SUBSCRIBE = 2 };

/* One face frame, published or received: 168 bytes, no implicit padding. */
typedef struct facecast_frame {
  uint32_t participant_id; /* Received: who sent it (from the server's roster). Publish: ignored. */
  uint32_t sequence;       /* Received: the sender's frame number. Publish: assigned by us. */
  uint64_t capture_time_us;              /* facecast_now_us() clock. Publish: 0 = now. */
  float weights[FACECAST_CHANNEL_COUNT]; /* In [0, 1], channel order above. */
  float position_m[3];    /* Head position, metres (right-handed, +y up, -z forward, as glTF). */
  float rotation_wxyz[4]; /* Head orientation, unit quaternion w, x, y, z. */
  float confidence;       /* In [0, 1]: how much the sender trusts this frame. */
  uint8_t flags;          /* FACECAST_FLAG_* bits. */
  uint8_t reserved[7];    /* Zero. */
} facecast_frame;

/* What facecast_sample() did to make the frame it returns. */
typedef enum facecast_sample_state {
  FACECAST_SAMPLE_INTERPOLATED = 0, /* Between two received frames. */
  FACECAST_SAMPLE_HELD = 1,         /* Before the first or just after the newest frame, as is. */
  FACECAST_SAMPLE_FADING = 2,       /* Frames stopped: fading towards neutral. */
  FACECAST_SAMPLE_NEUTRAL = 3       /* Faded out completely. */
} facecast_sample_state;

typedef enum facecast_event_kind {
  FACECAST_EVENT_CONNECTED = 0,    /* participant_id = our own id. */
  FACECAST_EVENT_DISCONNECTED = 1, /* reason says why; the library reconnects by itself except
                                      after FACECAST_DISCONNECT_REPLACED. */
  FACECAST_EVENT_JOINED = 2,       /* Another member is in the session (also for each one there
                                      when we join). */
  FACECAST_EVENT_LEFT = 3,
  FACECAST_EVENT_TIMED_OUT = 4,
  FACECAST_EVENT_DENIED = 5,    /* deny_reason: the server refused us; we retry. */
  FACECAST_EVENT_NEED_TOKEN = 6 /* The token expired: facecast_set_token_*() to go on. */
} facecast_event_kind;

enum {
  FACECAST_DISCONNECT_CLIENT_LEFT = 1,
  FACECAST_DISCONNECT_SERVER_STOPPING = 2,
  FACECAST_DISCONNECT_TIMED_OUT = 3,
  FACECAST_DISCONNECT_REPLACED = 4 /* The same token connected from elsewhere and took over. */
};
enum {
  FACECAST_DENY_TOKEN_EXPIRED = 1,
  FACECAST_DENY_SESSION_FULL = 2,
  FACECAST_DENY_SERVER_FULL = 3
};

typedef struct facecast_event {
  int32_t kind; /* facecast_event_kind */
  uint32_t participant_id;
  int32_t role;        /* FACECAST_ROLE_* of that participant */
  int32_t reason;      /* FACECAST_DISCONNECT_*, for FACECAST_EVENT_DISCONNECTED */
  int32_t deny_reason; /* FACECAST_DENY_*, for FACECAST_EVENT_DENIED */
  uint32_t reserved;
  uint64_t time_us; /* facecast_now_us() clock */
} facecast_event;

typedef struct facecast_member {
  uint32_t participant_id;
  int32_t role; /* FACECAST_ROLE_* */
} facecast_member;

typedef enum facecast_state {
  FACECAST_STATE_CONNECTING = 0,
  FACECAST_STATE_CHALLENGED = 1,
  FACECAST_STATE_CONNECTED = 2,
  FACECAST_STATE_WAITING = 3,    /* Disconnected; reconnecting shortly. */
  FACECAST_STATE_NEED_TOKEN = 4, /* The token expired: facecast_set_token_*(). */
  FACECAST_STATE_CLOSED = 5      /* Replaced, or auto_reconnect off: facecast_set_token_*(). */
} facecast_state;

#define FACECAST_DROP_REASON_SLOTS 32

/* The connection as a whole. */
typedef struct facecast_stats {
  int32_t state;           /* facecast_state */
  uint32_t participant_id; /* ours (from the token) */
  int32_t role;            /* ours, FACECAST_ROLE_* */
  int32_t clock_valid;     /* 1 once the clock offset has been measured */
  int64_t clock_offset_us; /* server clock - local clock */
  int64_t clock_rtt_us;    /* round trip of the sample the offset comes from */
  uint64_t packets_in, packets_out, frames_sent, frames_received;
  uint64_t dropped; /* datagrams that failed to parse, authenticate, or were replayed */
  /* The same by why; index i is named by facecast_drop_reason_name(i). */
  uint64_t dropped_by_reason[FACECAST_DROP_REASON_SLOTS];
  uint64_t connects, events_dropped;
} facecast_stats;

/* How one other member's frames arrive. */
typedef struct facecast_member_stats {
  uint64_t frames_received;
  uint64_t last_arrival_us; /* facecast_now_us() clock; 0 = none yet */
  double buffer_delay_ms;   /* the jitter buffer's playout delay */
  double jitter_ms;         /* arrival jitter (RFC 3550) */
  double loss;              /* estimated fraction of its frames lost */
} facecast_member_stats;

/* Connection options: facecast_options_init() fills the defaults, then change what you need. */
typedef struct facecast_options {
  uint32_t struct_size;        /* sizeof(facecast_options), set by facecast_options_init() */
  int32_t auto_reconnect;      /* 1 (default): reconnect by itself after a timeout or restart */
  const char* server_override; /* "HOST:PORT" instead of the token's server, or NULL */
  double dispatch_hz;          /* 0 (default): callbacks run only in facecast_dispatch() on your
                                  thread; > 0: a library thread dispatches this often */
  double min_delay_ms;         /* jitter buffer playout delay bounds: 15, 300 */
  double max_delay_ms;
} facecast_options;

typedef struct facecast_client facecast_client; /* opaque */

typedef void (*facecast_event_callback)(void* user, const facecast_event* event);
typedef void (*facecast_frame_callback)(void* user, const facecast_frame* frame,
                                        facecast_sample_state state);

/* --- The library --------------------------------------------------------------------------- */

/* Why the last failing call on this thread failed ("" when none did). Never NULL. */
FACECAST_API const char* facecast_last_error(void) FACECAST_NOEXCEPT;
/* "FACECAST_OK", "FACECAST_ERR_TOKEN", ...; "unknown status" for other values. */
FACECAST_API const char* facecast_status_name(int status) FACECAST_NOEXCEPT;
/* The library's version (of the .so actually loaded: compare with FACECAST_VERSION_*). */
FACECAST_API facecast_status facecast_version(int* major, int* minor, int* patch) FACECAST_NOEXCEPT;
/* The channel schema of facecast_frame.weights: id, version and channel count. */
FACECAST_API facecast_status facecast_schema(int* id, int* version,
                                             int* channel_count) FACECAST_NOEXCEPT;
/* The ARKit name of channel `index` ("browInnerUp", ...), or NULL when out of range. */
FACECAST_API const char* facecast_channel_name(int index) FACECAST_NOEXCEPT;
/* The name of drop reason `index` of facecast_stats.dropped_by_reason, or NULL when unused. */
FACECAST_API const char* facecast_drop_reason_name(int index) FACECAST_NOEXCEPT;
/* The library's monotonic clock, microseconds. */
FACECAST_API uint64_t facecast_now_us(void) FACECAST_NOEXCEPT;

FACECAST_API facecast_status facecast_options_init(facecast_options* options) FACECAST_NOEXCEPT;
/* A neutral frame: weights 0, identity rotation, confidence 1, capture time 0 (= now). */
FACECAST_API facecast_status facecast_frame_init(facecast_frame* frame) FACECAST_NOEXCEPT;

/* --- Connecting -------------------------------------------------------------------------------
 * Returns at once with a handle that connects in the background (FACECAST_EVENT_CONNECTED, or
 * facecast_get_stats().state == FACECAST_STATE_CONNECTED, says when). The token is the 448-byte
 * token file facecast-token writes, or an older 384-byte one (shared/PROTOCOL.md, "Connect
 * token"). `options` may be NULL. */
FACECAST_API facecast_status facecast_connect_file(const char* token_path,
                                                   const facecast_options* options,
                                                   facecast_client** out) FACECAST_NOEXCEPT;
FACECAST_API facecast_status facecast_connect_bytes(const void* token, size_t size,
                                                    const facecast_options* options,
                                                    facecast_client** out) FACECAST_NOEXCEPT;
/* Replaces the token (after FACECAST_EVENT_NEED_TOKEN, or to rejoin after being replaced) and
 * connects again with it. */
FACECAST_API facecast_status facecast_set_token_file(facecast_client* client,
                                                     const char* token_path) FACECAST_NOEXCEPT;
FACECAST_API facecast_status facecast_set_token_bytes(facecast_client* client, const void* token,
                                                      size_t size) FACECAST_NOEXCEPT;
/* Says goodbye to the server, stops the handle's threads and frees it. NULL is fine. */
FACECAST_API facecast_status facecast_disconnect(facecast_client* client) FACECAST_NOEXCEPT;

/* --- Publishing ---------------------------------------------------------------------------- */

/* Sends one frame to the session (participant_id and sequence are filled in by the library).
 * FACECAST_ERR_NOT_CONNECTED until connected; FACECAST_ERR_ROLE with a subscribe token. */
FACECAST_API facecast_status facecast_publish(facecast_client* client,
                                              const facecast_frame* frame) FACECAST_NOEXCEPT;

/* --- Receiving ----------------------------------------------------------------------------- */

/* Pops the oldest pending event: FACECAST_OK, or FACECAST_EMPTY when there is none. The queue
 * holds 256 events; older ones are dropped (facecast_stats.events_dropped). */
FACECAST_API facecast_status facecast_poll_event(facecast_client* client,
                                                 facecast_event* out) FACECAST_NOEXCEPT;
/* The other members now (our own id is never in it): writes up to `capacity` of them to `out`
 * and their number to `*count` (which may exceed `capacity`: call again with more room). */
FACECAST_API facecast_status facecast_roster(facecast_client* client, facecast_member* out,
                                             size_t capacity, size_t* count) FACECAST_NOEXCEPT;
/* The frame of `participant_id` to show at `now_us` (facecast_now_us() clock): interpolated
 * between the two received frames around the playout time, held, then faded to neutral when
 * frames stop. FACECAST_ERR_NOT_FOUND when that participant is not in the roster or has sent
 * nothing yet. `state` may be NULL. */
FACECAST_API facecast_status facecast_sample(facecast_client* client, uint32_t participant_id,
                                             uint64_t now_us, facecast_frame* out,
                                             facecast_sample_state* state) FACECAST_NOEXCEPT;

/* Callbacks (see CALLBACKS above). NULL unregisters. While an event callback is registered,
 * facecast_dispatch() hands it every pending event (so facecast_poll_event() finds none); while a
 * frame callback is registered, facecast_dispatch() samples every member at facecast_now_us() and
 * hands it each frame. */
FACECAST_API facecast_status facecast_set_event_callback(facecast_client* client,
                                                         facecast_event_callback callback,
                                                         void* user) FACECAST_NOEXCEPT;
FACECAST_API facecast_status facecast_set_frame_callback(facecast_client* client,
                                                         facecast_frame_callback callback,
                                                         void* user) FACECAST_NOEXCEPT;
/* Runs the callbacks now, on this thread; `*calls` (may be NULL) says how many were made. */
FACECAST_API facecast_status facecast_dispatch(facecast_client* client,
                                               size_t* calls) FACECAST_NOEXCEPT;

/* --- Statistics ---------------------------------------------------------------------------- */

FACECAST_API facecast_status facecast_get_stats(facecast_client* client,
                                                facecast_stats* out) FACECAST_NOEXCEPT;
/* FACECAST_ERR_NOT_FOUND when that participant is not in the roster. */
FACECAST_API facecast_status facecast_get_member_stats(
    facecast_client* client, uint32_t participant_id, facecast_member_stats* out) FACECAST_NOEXCEPT;

/* NOLINTEND(readability-identifier-naming) */

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* FACECAST_FACECAST_H_ */
