/* topoplan C API (C99).
 *
 * Objects
 *   tp_model   immutable weights of one network (planner GNN, link classifier or policy);
 *              shareable by any number of threads once loaded.
 *   tp_state   per-thread mutable memory for one model: scratch sized up front (owned or caller
 *              memory), recurrent state of the policy, the planner's cached plan.
 *   tp_map     a topological map of fixed capacity (nodes, features, edge probabilities).
 *
 * Thread safety
 *   - tp_model: after tp_model_load_* returns, every function taking `const tp_model*` may be
 *     called from any thread concurrently. Free it only after every state made from it is freed.
 *   - tp_state and tp_map: not thread-safe; one thread at a time per object. Different objects
 *     may be used concurrently.
 *   - Nothing in this library keeps global mutable state.
 *
 * Errors
 *   Every function that can fail returns a tp_status (TP_OK = 0). tp_status_string(code) is a
 *   static message for any int (values that are no code give "unknown status code").
 *   tp_state_errmsg / tp_map_errmsg give the detail of the last failure on that handle: "" (the
 *   empty string) before any failure, unchanged by successful calls, overwritten by the next
 *   failure. The planning calls (tp_plan_next_waypoint, tp_planner_plan) and
 *   tp_map_insert_linked put their detail on the map, the link and policy calls on their state.
 *   Models are immutable and shared, so model loading writes its detail into a caller buffer.
 *   A failing call changes no state, with one exception: a function that creates an object
 *   (tp_model_load_*, tp_state_create*, tp_map_create) sets *out to NULL when it fails, so a
 *   caller never holds a stale handle. Functions on a NULL handle return TP_ERR_NULL_ARGUMENT;
 *   the getters that return a value instead (tp_map_size, tp_map_capacity, tp_map_feature_dim,
 *   tp_model_state_bytes, tp_state_network_passes) return 0 for NULL, tp_model_get_kind returns
 *   TP_MODEL_PLANNER, and the *_errmsg functions return "map is NULL" / "state is NULL".
 *   Enum arguments and fields are read as plain ints: a value outside its enum is refused with
 *   TP_ERR_INVALID_ARGUMENT.
 *
 * Units and frames
 *   Positions (x, y) are metres in the map's world frame, any origin; headings are radians,
 *   counter-clockwise from the +x axis (the simulator's yaw). The planner reads positions only
 *   (through the distances D); headings matter to the link classifier (relative poses) and to
 *   the caller's controller. Nodes so far apart that their distance overflows a float (about
 *   1.8e19 m) make planning fail with TP_ERR_NOT_FINITE.
 *
 * Memory
 *   Allocation happens only in *_load_*, *_create* and tp_map_create (a state runs one warm-up
 *   pass there). tp_plan_next_waypoint(), tp_planner_plan(), tp_policy_step(), tp_link_* and the
 *   map calls never allocate, with one exception: TP_BACKEND_DNNL (also what TP_BACKEND_DEFAULT
 *   picks when oneDNN is built in) on a CPU without AVX-512, where the products go to oneDNN,
 *   which allocates and frees small argument maps inside each primitive execution (nothing is
 *   retained between calls). With TP_BACKEND_EIGEN, or TP_BACKEND_DNNL on a CPU with AVX-512
 *   (the host backend's own kernels: fused GRU step, packed GEMM), they never allocate; hard
 *   real-time users on CPUs without AVX-512 should choose the Eigen backend.
 *
 * Bare metal (Cortex-M, docs/firmware.md)
 *   A build with TOPOPLAN_BARE_METAL has no file system and no threads:
 *   tp_model_load_file returns TP_ERR_UNSUPPORTED (load from a buffer in flash), and a float
 *   planner state with threads > 1 is TP_ERR_UNSUPPORTED. Built without exceptions, a failed
 *   allocation at init aborts instead of returning TP_ERR_OUT_OF_MEMORY.
 *
 * Ownership and nullability are documented per function: "borrowed" pointers are read during
 * the call only unless said otherwise.
 */
#ifndef TOPOPLAN_H
#define TOPOPLAN_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- status codes: one list for the C API and the C++ runtime ----------------------------- */
/* Codes are stable: new codes are appended, existing values never change. */
typedef enum tp_status {
  TP_OK = 0,
  /* generic argument errors */
  TP_ERR_NULL_ARGUMENT = 1,      /* a required pointer is NULL */
  TP_ERR_INVALID_ARGUMENT = 2,   /* an argument is outside its documented range */
  TP_ERR_OUT_OF_RANGE = 3,       /* a node index is not a node of the map */
  TP_ERR_NOT_FINITE = 4,         /* a NaN or infinity where a finite number is required */
  TP_ERR_PROBABILITY_RANGE = 5,  /* an edge probability outside [0, 1] */
  TP_ERR_SIZE_MISMATCH = 6,      /* a vector or buffer has the wrong length */
  TP_ERR_CAPACITY = 7,           /* the map or a buffer is full */
  TP_ERR_BUFFER_TOO_SMALL = 8,   /* caller memory smaller than required */
  TP_ERR_OUT_OF_MEMORY = 9,      /* an allocation failed (only at init time) */
  TP_ERR_WRONG_MODEL_KIND = 10,  /* e.g. a policy weight file given where a planner is needed */
  TP_ERR_NO_PATH = 11,           /* the target cannot be reached from the source */
  TP_ERR_EMPTY_MAP = 12,         /* the operation needs at least one node */
  TP_ERR_IO = 13,                /* a file could not be opened, read, mapped or written */
  TP_ERR_UNSUPPORTED = 14,       /* a valid request this build cannot serve */
  /* weight file (.tpw / .safetensors) errors: one per way a file can be wrong */
  TP_ERR_FILE_TRUNCATED = 20,    /* shorter than its header or table says */
  TP_ERR_BAD_MAGIC = 21,         /* not a .tpw file */
  TP_ERR_BAD_VERSION = 22,       /* format version this reader does not know */
  TP_ERR_BAD_HEADER = 23,        /* header fields inconsistent (sizes, counts, reserved bytes) */
  TP_ERR_BAD_CHECKSUM = 24,      /* CRC32 mismatch */
  TP_ERR_SIZE_OVERFLOW = 25,     /* a size or shape product overflows */
  TP_ERR_BAD_OFFSET = 26,        /* tensor data out of bounds */
  TP_ERR_MISALIGNED = 27,        /* tensor data not 64-byte aligned */
  TP_ERR_OVERLAP = 28,           /* two tensors share bytes */
  TP_ERR_BAD_DTYPE = 29,         /* unknown dtype or dtype not allowed for the tensor */
  TP_ERR_BAD_NAME = 30,          /* tensor name empty, not terminated or duplicated */
  TP_ERR_MISSING_TENSOR = 31,    /* the model kind needs a tensor the file lacks */
  TP_ERR_UNEXPECTED_TENSOR = 32, /* the file has a tensor the model kind does not use */
  TP_ERR_BAD_SHAPE = 33,         /* a tensor's shape disagrees with the hyper-parameters */
  TP_ERR_BAD_HYPERPARAMETER = 34,/* a hyper-parameter missing or outside its range */
  TP_ERR_BAD_QUANTIZATION = 35,  /* quantization parameters inconsistent or not representable:
                                    a scale not positive and finite, a weight zero point not 0,
                                    a requantization multiplier or a bias an int8 model cannot
                                    hold (docs/tpw-format.md, "Quantized planner", "Quantized
                                    link classifier and policy") */
  TP_ERR_PARSE = 36,             /* a text input (JSON, URDF, floor plan) could not be parsed */
  TP_ERR_STATE_MISMATCH = 37,    /* a state object used with a model it was not made for */
  TP_ERR_MODEL_INPUT = 38,       /* the model reads an input the caller cannot supply (e.g. a
                                    planner that reads ground-truth adjacency only) */
  TP_STATUS_COUNT_               /* not a code: one past the last */
} tp_status;

/* Static English text for a code; never NULL, never needs freeing. */
const char* tp_status_string(tp_status status);

/* ---- version ------------------------------------------------------------------------------ */
/* the project's one version: CMakeLists.txt reads these three lines */
#define TOPOPLAN_VERSION_MAJOR 0
#define TOPOPLAN_VERSION_MINOR 2
#define TOPOPLAN_VERSION_PATCH 0
#define TOPOPLAN_STRINGIFY_(x) #x
#define TOPOPLAN_STRINGIFY(x) TOPOPLAN_STRINGIFY_(x)
#define TOPOPLAN_VERSION_STRING                                                  \
  TOPOPLAN_STRINGIFY(TOPOPLAN_VERSION_MAJOR) "." TOPOPLAN_STRINGIFY(TOPOPLAN_VERSION_MINOR) "." \
      TOPOPLAN_STRINGIFY(TOPOPLAN_VERSION_PATCH)
/* X * 1000000 + Y * 1000 + Z, as SQLITE_VERSION_NUMBER */
#define TOPOPLAN_VERSION_NUMBER \
  (TOPOPLAN_VERSION_MAJOR * 1000000 + TOPOPLAN_VERSION_MINOR * 1000 + TOPOPLAN_VERSION_PATCH)

/* The version of the library actually linked (compare with TOPOPLAN_VERSION_NUMBER). */
int tp_version_number(void);
const char* tp_version_string(void);
/* Nonzero when the library this program runs with can serve a program compiled against this
 * header: the same major version and, before 1.0, the same minor (0.x minors change the ABI, and
 * the shared library's SONAME, libtopoplan.so.0.2, says so; patches never do). Call it once at
 * start-up, before loading a model: the examples refuse to run when it is 0. */
static inline int tp_version_compatible(void) {
  const int linked = tp_version_number();
  return linked / 1000000 == TOPOPLAN_VERSION_MAJOR &&
         (TOPOPLAN_VERSION_MAJOR > 0 || linked / 1000 % 1000 == TOPOPLAN_VERSION_MINOR);
}

/* ---- handles ------------------------------------------------------------------------------ */
typedef struct tp_model tp_model;
typedef struct tp_state tp_state;
typedef struct tp_map tp_map;

typedef enum tp_model_kind {
  TP_MODEL_PLANNER = 1, /* the planner GNN */
  TP_MODEL_LINK = 2,    /* observation encoder + f_link */
  TP_MODEL_POLICY = 3   /* recurrent AtariNet policy (local or explorative) */
} tp_model_kind;

typedef enum tp_backend {
  TP_BACKEND_DEFAULT = -1, /* the fastest available */
  TP_BACKEND_EIGEN = 0,    /* portable, always present */
  TP_BACKEND_DNNL = 1,     /* oneDNN, when compiled in (else TP_ERR_UNSUPPORTED) */
  TP_BACKEND_DNNL_BF16 = 2 /* TP_BACKEND_DNNL with bf16 inference of the GRU of a float planner or
                              policy: its fused step multiplies bf16-rounded weights and inputs,
                              sums in fp32 (next-hop agreement with fp32 0.995 on the shipped
                              planner, docs/tpw-format.md). CPUs with AVX512-BF16 only (else
                              TP_ERR_UNSUPPORTED); the link classifier and int8 models run as
                              with TP_BACKEND_DNNL. */
} tp_backend;

/* ---- models ------------------------------------------------------------------------------- */
/* Loads a .tpw file (docs/tpw-format.md) by mapping it read-only (zero-copy). A quantized
 * planner file (`topoplan quantize`) gives an int8 planner: the same calls plan with it, its
 * passes split among a state's threads as a float planner's are (the same bits for any thread
 * count); a quantized link classifier or policy
 * file gives the int8 model, which tp_link_* and tp_policy_step run the same way. *out
 * receives a new model on TP_OK and is set to NULL otherwise. `detail` (nullable, capacity `detail_size`)
 * receives the reason of a failure (not for TP_ERR_NULL_ARGUMENT or TP_ERR_OUT_OF_MEMORY: left as
 * it was); it is not written on success. Every way a file can be wrong has its own status
 * (TP_ERR_FILE_TRUNCATED ... TP_ERR_BAD_QUANTIZATION), and a float weight that is NaN or
 * infinite is TP_ERR_NOT_FINITE (the detail names the tensor and the element). */
tp_status tp_model_load_file(const char* path, tp_model** out, char* detail, size_t detail_size);
/* Loads from memory without copying: `data` (64-byte aligned, e.g. in flash; else
 * TP_ERR_MISALIGNED) is borrowed for the model's whole life. */
tp_status tp_model_load_buffer(const void* data, size_t size, tp_model** out, char* detail,
                               size_t detail_size);
/* NULL is accepted and ignored. */
void tp_model_free(tp_model* model);
/* The model's kind; TP_MODEL_PLANNER for NULL. */
tp_model_kind tp_model_get_kind(const tp_model* model);
/* Reads an integer hyper-parameter from the weight file header (e.g. "N", "K", "steps"). An
 * optional key that the file leaves out (the planner's "pair_inputs", "symbolic_inputs") reads
 * as its default, 0;
 * a key the model does not have is TP_ERR_BAD_HYPERPARAMETER. */
tp_status tp_model_hparam(const tp_model* model, const char* key, int64_t* value);
/* Bytes of caller memory a state of this model needs (for tp_state_create_in): every buffer
 * whose size grows with the model (network scratch, the planner's packed inputs and cached
 * plan, the policy's recurrent state). */
size_t tp_model_state_bytes(const tp_model* model);

/* ---- per-thread state --------------------------------------------------------------------- */
/* Allocates a state for `model` (which must outlive it). threads in [1, 64] (else
 * TP_ERR_INVALID_ARGUMENT): a planner state with threads > 1 starts threads - 1 worker threads
 * of its own (at most N - 1), which split each network pass by node rows and are joined by
 * tp_state_free; link and policy states run on the calling thread whatever `threads` says.
 * backend: TP_ERR_INVALID_ARGUMENT for a value that is not a tp_backend, TP_ERR_UNSUPPORTED for
 * TP_BACKEND_DNNL in a build without oneDNN and for TP_BACKEND_DNNL_BF16 without AVX512-BF16
 * (or without oneDNN). Every state runs one warm-up pass at creation
 * (planner: a graph of N and one of N - 1 nodes; link: an encode and f_link; policy: a step, its
 * hidden state then cleared): TP_ERR_NOT_FINITE when its output is not finite (finite weights so
 * large that a product overflows). *out is NULL on failure. */
tp_status tp_state_create(const tp_model* model, tp_backend backend, int threads, tp_state** out);
/* Uses caller memory `memory` (64-byte aligned, else TP_ERR_MISALIGNED; >= tp_model_state_bytes(
 * model) bytes, else TP_ERR_BUFFER_TOO_SMALL) for every buffer that grows with the model; the
 * memory is borrowed and must outlive the state (and not be used for anything else meanwhile).
 * Still allocated here, once: the handle itself (a few hundred bytes), and on TP_BACKEND_DNNL
 * the backend's objects (oneDNN primitives); the warm-up pass also allocates and frees
 * temporaries. One thread (threads = 1). */
tp_status tp_state_create_in(const tp_model* model, tp_backend backend, void* memory, size_t bytes,
                             tp_state** out);
/* NULL is accepted and ignored. */
void tp_state_free(tp_state* state);
/* The last failure's detail on this state ("" before any; "state is NULL" for NULL). */
const char* tp_state_errmsg(const tp_state* state);
/* Number of network passes this state has run (a planner state counts forward passes; the
 * plan cache makes repeated queries on an unchanged map and target cost none). */
int64_t tp_state_network_passes(const tp_state* state);

/* ---- topological map ---------------------------------------------------------------------- */
/* capacity: the most nodes the map holds, in [1, 4096]; feature_dim: K, in [0, 65536] (0 = no
 * features); sigma: eq. 7 kernel width in metres (finite, > 0); else TP_ERR_INVALID_ARGUMENT.
 * All the map's memory is allocated here. The capacity need not equal a planner's N: a map of
 * capacity N fills up exactly when the planner is full, which is the usual choice. With a larger
 * capacity, neural planning fails with TP_ERR_CAPACITY once the map holds more than N nodes
 * (detail: "the graph has 33 nodes, this planner takes at most 32 (its N)"; symbolic planners
 * take any size); a planner with use_visual = 1 needs feature_dim = its K
 * (else TP_ERR_SIZE_MISMATCH when planning). */
tp_status tp_map_create(int capacity, int feature_dim, float sigma, tp_map** out);
/* NULL is accepted and ignored. */
void tp_map_free(tp_map* map);
/* The last failure's detail on this map ("" before any; "map is NULL" for NULL). */
const char* tp_map_errmsg(const tp_map* map);
/* 0 for NULL. */
int tp_map_size(const tp_map* map);
int tp_map_capacity(const tp_map* map);
int tp_map_feature_dim(const tp_map* map);

/* Adds a node at (x, y, heading) (metres, radians: see "Units and frames"). `feature`
 * (feature_dim floats) may be NULL iff feature_dim is 0. `probs_to[j]` = E[new][j],
 * `probs_from[j]` = E[j][new] for the tp_map_size() existing nodes (nullable: zeros); E[new][new]
 * is set to 1. Below capacity the node takes slot tp_map_size(). When full, the most redundant
 * node (eq. 7: the largest summed Gaussian kernel to all nodes, the new one included) is
 * replaced in place; *slot (nullable) receives the slot used, or -1 if the new node was the
 * most redundant and was dropped. Slot ids never move, but a replaced slot is a new place: a
 * node id kept from before (a stored target_node) then names the new node, so a caller that
 * stores ids checks *slot after each insert into a full map. When a node is replaced,
 * probs_to/probs_from are indexed by the slots before the call, and the replaced slot's entry
 * is ignored. Errors (nothing changes): TP_ERR_NOT_FINITE, TP_ERR_NULL_ARGUMENT,
 * TP_ERR_PROBABILITY_RANGE. */
tp_status tp_map_insert(tp_map* map, float x, float y, float heading, const float* feature,
                        const float* probs_to, const float* probs_from, int* slot);
/* Adds a node whose E entries come from a link-classifier model run on the stored features
 * (`link_state` is a state of a TP_MODEL_LINK model with K = feature_dim). */
tp_status tp_map_insert_linked(tp_map* map, float x, float y, float heading, const float* feature,
                               tp_state* link_state, int* slot);
/* E[i][j] = p (and E[j][i] when symmetric != 0); p in [0, 1]. */
tp_status tp_map_set_edge(tp_map* map, int i, int j, float p, int symmetric);
tp_status tp_map_get_edge(const tp_map* map, int i, int j, float* p);
tp_status tp_map_node_position(const tp_map* map, int node, float* x, float* y);
/* Nearest node to (x, y). */
tp_status tp_map_nearest_node(const tp_map* map, float x, float y, int* node);
/* Target node by mean cosine similarity to `count` feature vectors (count x feature_dim). */
tp_status tp_map_find_target(const tp_map* map, const float* target_features, int count,
                             int* node, float* similarity);

/* ---- planning ----------------------------------------------------------------------------- */
typedef enum tp_planner_kind {
  TP_PLANNER_NEURAL = 0,       /* the planner GNN (needs a planner state) */
  TP_PLANNER_THRESHOLD = 1,    /* Dijkstra on E >= threshold, cost D */
  TP_PLANNER_CUSTOM_COST = 2,  /* Dijkstra on D - lambda log E (eq. 8) */
  TP_PLANNER_BELLMAN_FORD = 3  /* Bellman-Ford on D - lambda log E */
} tp_planner_kind;

/* What a node whose next-hop chain does not reach the target gets instead. One network pass
 * gives every node's next hop, so the chain of argmax hops from the robot's node is followed to
 * the end on every plan (O(N)): when it cycles, the waypoint says so (tp_waypoint.loop) and the
 * request's fallback chooses the next node. A symbolic fallback also serves a symbolic planner's
 * nodes without a path. */
typedef enum tp_fallback {
  TP_FALLBACK_NONE = 0,        /* keep the planner's own next node; the loop is only reported */
  TP_FALLBACK_SAMPLE = 1,      /* a node sampled from the planner's distribution A (seeded) */
  TP_FALLBACK_THRESHOLD = 2,   /* the threshold planner's next node (request.threshold) */
  TP_FALLBACK_CUSTOM_COST = 3, /* the custom-cost planner's next node (request.lambda) */
  TP_FALLBACK_BELLMAN_FORD = 4 /* the Bellman-Ford planner's next node (request.lambda) */
} tp_fallback;

typedef struct tp_plan_request {
  tp_planner_kind planner;
  /* where the robot is: a node (current_node >= 0) or a position (current_node = -1: the
   * nearest node to (x, y) is used) */
  int current_node;
  float x, y;
  /* the goal: a node (target_node >= 0), or target features (target_node = -1:
   * target_features holds target_count x feature_dim floats, borrowed) */
  int target_node;
  const float* target_features;
  int target_count;
  float threshold; /* TP_PLANNER_THRESHOLD and TP_FALLBACK_THRESHOLD, in [0, 1] */
  float lambda;    /* TP_PLANNER_CUSTOM_COST, TP_PLANNER_BELLMAN_FORD and their fallbacks, >= 0 */
  int sample;      /* neural only: 0 = argmax of A (deterministic); 1 = sample A with seed */
  uint64_t seed;   /* the draw of sample = 1 (and of TP_FALLBACK_SAMPLE) */
  tp_fallback fallback; /* since 0.2.0 */
} tp_plan_request;

/* A request with every field's default: planner TP_PLANNER_NEURAL, current_node 0, x = y = 0,
 * target_node 0, target_features NULL, target_count 0, threshold 0.5, lambda 1, sample 0,
 * seed 0, fallback TP_FALLBACK_NONE. Start from it, so that fields added in later versions get
 * their defaults. */
tp_plan_request tp_plan_request_default(void);

typedef struct tp_waypoint {
  int current_node; /* the node planned from (after nearest-node lookup) */
  int target_node;  /* the node planned to (after target lookup) */
  int next_node;    /* next node to drive to (== target_node when already there) */
  float x, y;       /* its position */
  float cost;       /* what the planner that chose next_node minimises, summed to the target:
                       TP_PLANNER_THRESHOLD: metres (D along the path); TP_PLANNER_CUSTOM_COST
                       and TP_PLANNER_BELLMAN_FORD: D - lambda log E summed (metres, plus lambda
                       times nats); neural: -log A[current][next], the nats of one step (0 at
                       the target); a symbolic fallback's node carries that fallback's cost */
  int loop;         /* since 0.2.0: 1 when the neural planner's argmax chain from current_node
                       cycles without reaching target_node */
  tp_fallback fallback_used; /* since 0.2.0: what chose next_node instead of the planner
                       (TP_FALLBACK_NONE when the planner's own node was kept) */
} tp_waypoint;

/* The next waypoint toward the target. `state` is a planner state (TP_PLANNER_NEURAL) or NULL
 * (symbolic planners use the map's own planner). One network pass answers every node: the
 * result is cached in the state per (map, map version, target, request options), so a second
 * call with the same map and target does not rerun the network; any map edit makes a new
 * version. With sample = 1 the cache keeps the distribution A, and each call draws from it with
 * Rng(seed): the same seed repeats the same node, another seed gives a new draw without a new
 * pass. Allocates nothing (the exception: "Memory" above).
 * Inputs follow one rule for every caller (the command line, the navigator, the evaluator): the
 * planner sees no self-edges (E_ii is read as 0), and a planner file that reads ground-truth
 * adjacency only (a sanity-check model) is refused with TP_ERR_MODEL_INPUT: a map holds no
 * ground truth. Errors: TP_ERR_EMPTY_MAP, TP_ERR_OUT_OF_RANGE (nodes), TP_ERR_INVALID_ARGUMENT
 * (request fields), TP_ERR_CAPACITY (more nodes than the planner's N), TP_ERR_SIZE_MISMATCH
 * (features), TP_ERR_WRONG_MODEL_KIND (not a planner state), TP_ERR_NO_PATH (a symbolic planner
 * without a path, and no fallback that has one), TP_ERR_NOT_FINITE (a non-finite input, or the
 * network's output overflowed: the cached plan is then dropped). Details on tp_map_errmsg. */
tp_status tp_plan_next_waypoint(tp_map* map, tp_state* state, const tp_plan_request* request,
                                tp_waypoint* out);
/* The function's name before 0.2.1, kept as a macro: code written for it compiles unchanged, and
 * the library exports only tp_* names. */
#define plan_next_waypoint tp_plan_next_waypoint

/* Every node's next node (-1 = none) and cost toward `request`'s target, as plan_next_waypoint
 * would decide them from that node (fallback applied; with sample = 1 one draw per node in index
 * order from Rng(seed); cost is INFINITY where next is -1), and optionally the path from the
 * current node along the decisions without sampling (path_capacity entries, the current and the
 * target node included; *path_length receives the count; TP_ERR_NO_PATH when it loops or breaks
 * before the target; TP_ERR_BUFFER_TOO_SMALL when the path has more than path_capacity nodes,
 * with *path_length 0 — tp_map_size() entries always suffice). next_hop and cost hold
 * tp_map_size() entries; each array is nullable. */
tp_status tp_planner_plan(tp_map* map, tp_state* state, const tp_plan_request* request,
                          int* next_hop, float* cost, int* path, int path_capacity,
                          int* path_length);

/* ---- link classifier ---------------------------------------------------------------------- */
/* Encodes one observation into the model's K floats (the features tp_map_insert takes). The
 * observation is channels x image x image floats (hyper-parameters "channels", "image"), CHW:
 * for channels = 4, R, G, B in [0, 1] then depth in metres, the simulator's packing
 * (Renderer::pack_observation). Allocates nothing (the exception: "Memory" above). */
tp_status tp_link_encode(tp_state* link_state, const float* observation, float* feature);
/* P(line of sight) between two places from their features (K floats each) and poses
 * (x, y, heading: metres and radians as for the map). TP_ERR_NOT_FINITE for a non-finite
 * feature or pose, or an output that is not finite (weights that overflow); *probability is then
 * unchanged. */
tp_status tp_link_probability(tp_state* link_state, const float* feature_i, const float* pose_i,
                              const float* feature_j, const float* pose_j, float* probability);

/* ---- policy ------------------------------------------------------------------------------- */
typedef enum tp_action {
  TP_ACTION_FORWARD = 0,
  TP_ACTION_TURN_LEFT = 1,
  TP_ACTION_TURN_RIGHT = 2,
  TP_ACTION_STOP = 3
} tp_action;

/* Clears the policy's recurrent state (start of an episode). */
tp_status tp_policy_reset(tp_state* policy_state);
/* The STOP gate of tp_policy_step, in metres of goal distance (goal[0]): 0.18 for a new state,
 * the navigator's default (docs/ppo.md, "The STOP gate": the trained policies STOP a few
 * centimetres outside the 0.2 m success radius); 0 turns it off (the network's own STOP). It
 * applies to point-goal policies (goal_dim = 3) only. TP_ERR_INVALID_ARGUMENT for a negative
 * value, TP_ERR_NOT_FINITE for NaN or infinity, TP_ERR_WRONG_MODEL_KIND for a state of another
 * model; the gate is then unchanged. */
tp_status tp_policy_set_stop_gate(tp_state* policy_state, float metres);
/* One step: observation (channels x image x image floats, CHW, as for tp_link_encode) and goal
 * (goal_dim floats; NULL iff goal_dim = 0). With goal_dim = 3 the goal is [distance in metres,
 * cos(bearing), sin(bearing)], the bearing of the goal seen from the robot, counter-clockwise
 * from its heading (radians). Advances the recurrent state; writes the greedy action (the
 * largest logit, lowest index on ties; for a point-goal policy, a STOP while goal[0] is above
 * the state's STOP gate becomes the largest of the other three: tp_policy_set_stop_gate) and,
 * if not NULL, the 4 action logits (in tp_action order, as the network gave them) and the
 * value. TP_ERR_NOT_FINITE for a non-finite observation or goal, or an output that is not
 * finite (weights that overflow). On failure the recurrent state is unchanged. Allocates
 * nothing (the exception: "Memory" above). */
tp_status tp_policy_step(tp_state* policy_state, const float* observation, const float* goal,
                         tp_action* action, float* logits, float* value);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* TOPOPLAN_H */
