/* The C API exercised from C (compiled as C99): every bad argument returns its own status and
 * leaves the map unchanged. Each function returns NULL on success or a static description of
 * the first failed expectation; tests/capi/capi_test.cpp runs them under GoogleTest. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "topoplan.h"

#define EXPECT_STATUS(call, want)                                              \
  do {                                                                         \
    tp_status got_ = (call);                                                   \
    if (got_ != (want)) {                                                      \
      static char msg_[256];                                                   \
      snprintf(msg_, sizeof msg_, "%s:%d: %s returned %d (%s), expected %d (%s)", \
               __FILE__, __LINE__, #call, (int)got_, tp_status_string(got_),    \
               (int)(want), tp_status_string(want));                           \
      return msg_;                                                             \
    }                                                                          \
  } while (0)

#define EXPECT_TRUE(cond)                                                      \
  do {                                                                         \
    if (!(cond)) {                                                             \
      static char msg_[256];                                                   \
      snprintf(msg_, sizeof msg_, "%s:%d: expected %s", __FILE__, __LINE__, #cond); \
      return msg_;                                                             \
    }                                                                          \
  } while (0)

/* A snapshot of everything observable about a map, to prove a failed call changed nothing. */
typedef struct {
  int size;
  float x[16], y[16];
  float e[16][16];
} map_snapshot;

static void snapshot(const tp_map* m, map_snapshot* s) {
  int i, j;
  memset(s, 0, sizeof *s);
  s->size = tp_map_size(m);
  for (i = 0; i < s->size && i < 16; ++i) {
    tp_map_node_position(m, i, &s->x[i], &s->y[i]);
    for (j = 0; j < s->size && j < 16; ++j) tp_map_get_edge(m, i, j, &s->e[i][j]);
  }
}

static int same_snapshot(const map_snapshot* a, const map_snapshot* b) { return memcmp(a, b, sizeof *a) == 0; }

/* A 4-node corridor 0 - 1 - 2 - 3 with K-float features. */
static const char* build_corridor(tp_map* m, int K) {
  float feature[512];
  float probs[4];
  int i, k, slot;
  for (i = 0; i < 4; ++i) {
    for (k = 0; k < K && k < 512; ++k) feature[k] = (float)((i + 1) * (k % 7 + 1)) * 0.01f;
    for (k = 0; k < i; ++k) probs[k] = (k == i - 1) ? 0.9f : 0.05f;
    EXPECT_STATUS(tp_map_insert(m, 2.0f * (float)i, 0.0f, 0.0f, K > 0 ? feature : NULL, probs, probs, &slot), TP_OK);
    EXPECT_TRUE(slot == i);
  }
  return NULL;
}

const char* capi_c_versions(void) {
  EXPECT_TRUE(tp_version_number() == TOPOPLAN_VERSION_NUMBER);
  EXPECT_TRUE(strcmp(tp_version_string(), TOPOPLAN_VERSION_STRING) == 0);
  EXPECT_TRUE(tp_status_string(TP_OK) != NULL);
  EXPECT_TRUE(strcmp(tp_status_string((tp_status)9999), "unknown status code") == 0);
  return NULL;
}

/* Enum arguments and fields hold any int from C: values outside their enum are refused with
 * TP_ERR_INVALID_ARGUMENT (the C++ side reads them as raw ints; loading them as its enum types was
 * undefined behaviour that UBSan reported from tp_state_create). */
const char* capi_c_out_of_range_enums(const char* planner_path) {
  tp_model* planner = NULL;
  tp_state* state = NULL;
  tp_map* m = NULL;
  tp_plan_request r = tp_plan_request_default();
  tp_waypoint w;
  static unsigned char memory[1 << 20] __attribute__((aligned(64)));
  const int bad_backends[] = {7, -2, -9, 3, 1 << 20};
  size_t k;
  EXPECT_STATUS(tp_model_load_file(planner_path, &planner, NULL, 0), TP_OK);
  for (k = 0; k < sizeof bad_backends / sizeof bad_backends[0]; ++k) {
    state = (tp_state*)&r; /* overwritten with NULL on failure */
    EXPECT_STATUS(tp_state_create(planner, (tp_backend)bad_backends[k], 1, &state), TP_ERR_INVALID_ARGUMENT);
    EXPECT_TRUE(state == NULL);
    EXPECT_STATUS(tp_state_create_in(planner, (tp_backend)bad_backends[k], memory, sizeof memory, &state),
                  TP_ERR_INVALID_ARGUMENT);
    EXPECT_TRUE(state == NULL);
  }
  EXPECT_TRUE(strcmp(tp_status_string((tp_status)-1), "unknown status code") == 0);
  EXPECT_TRUE(strcmp(tp_status_string((tp_status)TP_STATUS_COUNT_), "unknown status code") == 0);
  EXPECT_TRUE(strcmp(tp_status_string((tp_status)(1 << 30)), "unknown status code") == 0);

  EXPECT_STATUS(tp_state_create(planner, TP_BACKEND_EIGEN, 1, &state), TP_OK);
  EXPECT_STATUS(tp_map_create(8, 0, 1.0f, &m), TP_OK);
  EXPECT_STATUS(tp_map_insert(m, 0, 0, 0, NULL, NULL, NULL, NULL), TP_OK);
  EXPECT_STATUS(tp_map_insert(m, 1, 0, 0, NULL, NULL, NULL, NULL), TP_OK);
  r.planner = (tp_planner_kind)-7;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.planner = (tp_planner_kind)4;
  EXPECT_STATUS(tp_planner_plan(m, state, &r, NULL, NULL, NULL, 0, NULL), TP_ERR_INVALID_ARGUMENT);
  r.planner = TP_PLANNER_THRESHOLD;
  r.fallback = (tp_fallback)5;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.fallback = (tp_fallback)-1;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.fallback = TP_FALLBACK_NONE;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w), TP_OK);
  tp_map_free(m);
  tp_state_free(state);
  tp_model_free(planner);
  return NULL;
}

const char* capi_c_map_bad_arguments(void) {
  tp_map* m = NULL;
  map_snapshot before, after;
  float nan_v = nanf("");
  /* one entry per existing node (the map has 4 when these are used) */
  float probs_bad[4] = {0.5f, 1.5f, 0.2f, 0.1f};
  float probs_nan[4] = {0.5f, 0.5f, 0.5f, 0.5f};
  float p = 0;
  int node = -1;
  const char* err;
  probs_nan[1] = nan_v;

  EXPECT_STATUS(tp_map_create(0, 0, 1.0f, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_map_create(8, -1, 1.0f, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_map_create(8, 0, nan_v, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_map_create(8, 0, -1.0f, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_map_create(100000, 0, 1.0f, &m), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_map_create(8, 0, 1.0f, NULL), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_map_create(8, 0, 1.0f, &m), TP_OK);
  EXPECT_STATUS(tp_map_nearest_node(m, 0, 0, &node), TP_ERR_EMPTY_MAP);
  err = build_corridor(m, 0);
  if (err) return err;
  snapshot(m, &before);

  /* every bad argument: its own status, and the map unchanged */
  EXPECT_STATUS(tp_map_insert(NULL, 0, 0, 0, NULL, NULL, NULL, NULL), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_map_insert(m, nan_v, 0, 0, NULL, NULL, NULL, NULL), TP_ERR_NOT_FINITE);
  EXPECT_STATUS(tp_map_insert(m, 0, INFINITY, 0, NULL, NULL, NULL, NULL), TP_ERR_NOT_FINITE);
  EXPECT_STATUS(tp_map_insert(m, 1, 1, 0, NULL, probs_bad, NULL, NULL), TP_ERR_PROBABILITY_RANGE);
  EXPECT_STATUS(tp_map_insert(m, 1, 1, 0, NULL, NULL, probs_bad, NULL), TP_ERR_PROBABILITY_RANGE);
  EXPECT_STATUS(tp_map_insert(m, 1, 1, 0, NULL, probs_nan, NULL, NULL), TP_ERR_NOT_FINITE);
  EXPECT_STATUS(tp_map_set_edge(m, 0, 4, 0.5f, 0), TP_ERR_OUT_OF_RANGE);
  EXPECT_STATUS(tp_map_set_edge(m, -1, 0, 0.5f, 0), TP_ERR_OUT_OF_RANGE);
  EXPECT_STATUS(tp_map_set_edge(m, 0, 1, -0.1f, 1), TP_ERR_PROBABILITY_RANGE);
  EXPECT_STATUS(tp_map_set_edge(m, 0, 1, 1.0001f, 1), TP_ERR_PROBABILITY_RANGE);
  EXPECT_STATUS(tp_map_set_edge(m, 0, 1, nan_v, 1), TP_ERR_NOT_FINITE);
  EXPECT_STATUS(tp_map_get_edge(m, 0, 9, &p), TP_ERR_OUT_OF_RANGE);
  EXPECT_STATUS(tp_map_node_position(m, 4, &p, &p), TP_ERR_OUT_OF_RANGE);
  EXPECT_STATUS(tp_map_nearest_node(m, nan_v, 0, &node), TP_ERR_NOT_FINITE);
  EXPECT_STATUS(tp_map_nearest_node(m, 0, 0, NULL), TP_ERR_NULL_ARGUMENT);
  EXPECT_TRUE(strlen(tp_map_errmsg(m)) > 0);
  snapshot(m, &after);
  EXPECT_TRUE(same_snapshot(&before, &after));

  /* good calls still work and do change the map */
  EXPECT_STATUS(tp_map_set_edge(m, 0, 3, 0.25f, 1), TP_OK);
  EXPECT_STATUS(tp_map_get_edge(m, 3, 0, &p), TP_OK);
  EXPECT_TRUE(p == 0.25f);
  EXPECT_STATUS(tp_map_nearest_node(m, 3.9f, 0.5f, &node), TP_OK);
  EXPECT_TRUE(node == 2);
  tp_map_free(m);
  tp_map_free(NULL);
  return NULL;
}

const char* capi_c_symbolic_planning(void) {
  tp_map* m = NULL;
  tp_plan_request r = tp_plan_request_default();
  tp_waypoint w;
  int hops[4], path[8], len = 0;
  float cost[4];
  map_snapshot before, after;
  const char* err;
  EXPECT_STATUS(tp_map_create(8, 0, 1.0f, &m), TP_OK);
  err = build_corridor(m, 0);
  if (err) return err;
  snapshot(m, &before);

  r.planner = TP_PLANNER_THRESHOLD;
  r.threshold = 0.5f;
  r.current_node = 0;
  r.target_node = 3;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_OK);
  EXPECT_TRUE(w.next_node == 1 && w.current_node == 0 && w.target_node == 3);
  EXPECT_TRUE(w.x == 2.0f && w.y == 0.0f);
  EXPECT_TRUE(fabsf(w.cost - 6.0f) < 1e-5f);
  EXPECT_STATUS(tp_planner_plan(m, NULL, &r, hops, cost, path, 8, &len), TP_OK);
  EXPECT_TRUE(len == 4 && path[0] == 0 && path[1] == 1 && path[2] == 2 && path[3] == 3);
  EXPECT_TRUE(hops[3] == 3 && cost[3] == 0.0f);

  /* from a position: the nearest node is 2 */
  r.current_node = -1;
  r.x = 4.2f;
  r.y = -0.3f;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_OK);
  EXPECT_TRUE(w.current_node == 2 && w.next_node == 3);

  /* a threshold above every edge: no path */
  r.current_node = 0;
  r.threshold = 0.95f;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_NO_PATH);

  /* bad requests */
  r = tp_plan_request_default();
  r.planner = TP_PLANNER_THRESHOLD;
  r.target_node = 3;
  EXPECT_STATUS(plan_next_waypoint(NULL, NULL, &r, &w), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(plan_next_waypoint(m, NULL, NULL, &w), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, NULL), TP_ERR_NULL_ARGUMENT);
  r.current_node = 4;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_OUT_OF_RANGE);
  r.current_node = -7;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_OUT_OF_RANGE);
  r.current_node = 0;
  r.target_node = 12;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_OUT_OF_RANGE);
  r.target_node = -1;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_NULL_ARGUMENT);
  r.target_node = 3;
  r.threshold = 1.5f;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.threshold = 0.5f;
  r.current_node = -1;
  r.x = nanf("");
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_NOT_FINITE);
  r.current_node = 0;
  r.planner = TP_PLANNER_CUSTOM_COST;
  r.lambda = -1.0f;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.planner = (tp_planner_kind)42;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_INVALID_ARGUMENT);
  r.planner = TP_PLANNER_NEURAL;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_ERR_NULL_ARGUMENT);

  /* custom cost and Bellman-Ford agree on the corridor */
  r.planner = TP_PLANNER_CUSTOM_COST;
  r.lambda = 1.0f;
  EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_OK);
  EXPECT_TRUE(w.next_node == 1);
  {
    float c1 = w.cost;
    r.planner = TP_PLANNER_BELLMAN_FORD;
    EXPECT_STATUS(plan_next_waypoint(m, NULL, &r, &w), TP_OK);
    EXPECT_TRUE(w.next_node == 1 && fabsf(w.cost - c1) < 1e-4f);
  }
  snapshot(m, &after);
  EXPECT_TRUE(same_snapshot(&before, &after));
  tp_map_free(m);
  return NULL;
}

/* Neural planning from C on a planner weight file (N >= 4, use_visual with K = feature_dim). */
const char* capi_c_neural_planning(const char* planner_path, const char* policy_path, int K) {
  tp_model* planner = NULL;
  tp_model* policy = NULL;
  tp_state* state = NULL;
  tp_state* policy_state = NULL;
  tp_map* m = NULL;
  tp_map* wrong_k = NULL;
  tp_plan_request r = tp_plan_request_default();
  tp_waypoint w1, w2;
  char detail[256];
  int64_t n_hp = 0;
  const char* err;

  EXPECT_STATUS(tp_model_load_file("/nonexistent.tpw", &planner, detail, sizeof detail), TP_ERR_IO);
  EXPECT_TRUE(planner == NULL && strlen(detail) > 0);
  EXPECT_STATUS(tp_model_load_file(NULL, &planner, NULL, 0), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_model_load_file(planner_path, NULL, NULL, 0), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_model_load_file(planner_path, &planner, detail, sizeof detail), TP_OK);
  EXPECT_TRUE(tp_model_get_kind(planner) == TP_MODEL_PLANNER);
  EXPECT_STATUS(tp_model_hparam(planner, "N", &n_hp), TP_OK);
  EXPECT_TRUE(n_hp >= 4);
  EXPECT_STATUS(tp_model_hparam(planner, "no_such_key", &n_hp), TP_ERR_BAD_HYPERPARAMETER);
  EXPECT_STATUS(tp_state_create(planner, TP_BACKEND_EIGEN, 0, &state), TP_ERR_INVALID_ARGUMENT);
  EXPECT_STATUS(tp_state_create(NULL, TP_BACKEND_EIGEN, 1, &state), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_state_create(planner, TP_BACKEND_EIGEN, 1, &state), TP_OK);
  EXPECT_STATUS(tp_model_load_file(policy_path, &policy, detail, sizeof detail), TP_OK);
  EXPECT_STATUS(tp_state_create(policy, TP_BACKEND_EIGEN, 1, &policy_state), TP_OK);

  EXPECT_STATUS(tp_map_create((int)n_hp, K, 1.0f, &m), TP_OK);
  err = build_corridor(m, K);
  if (err) return err;
  r.planner = TP_PLANNER_NEURAL;
  r.current_node = 0;
  r.target_node = 3;
  EXPECT_STATUS(plan_next_waypoint(m, policy_state, &r, &w1), TP_ERR_WRONG_MODEL_KIND);
  EXPECT_TRUE(tp_state_network_passes(state) == 0);
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w1), TP_OK);
  EXPECT_TRUE(w1.next_node >= 0 && w1.next_node < 4 && w1.target_node == 3);
  EXPECT_TRUE(tp_state_network_passes(state) == 1);
  /* same map, same target: answered from the one pass, bit-identical */
  r.current_node = 1;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w2), TP_OK);
  r.current_node = 0;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w2), TP_OK);
  EXPECT_TRUE(tp_state_network_passes(state) == 1);
  EXPECT_TRUE(memcmp(&w1, &w2, sizeof w1) == 0);
  /* a new target or a changed map reruns it */
  r.target_node = 2;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w2), TP_OK);
  EXPECT_TRUE(tp_state_network_passes(state) == 2);
  EXPECT_STATUS(tp_map_set_edge(m, 0, 2, 0.7f, 1), TP_OK);
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w2), TP_OK);
  EXPECT_TRUE(tp_state_network_passes(state) == 3);
  /* at the target: the target itself */
  r.current_node = 2;
  EXPECT_STATUS(plan_next_waypoint(m, state, &r, &w2), TP_OK);
  EXPECT_TRUE(w2.next_node == 2);

  /* wrong feature length: a map whose features the planner cannot read */
  if (K > 1) {
    EXPECT_STATUS(tp_map_create((int)n_hp, K - 1, 1.0f, &wrong_k), TP_OK);
    err = build_corridor(wrong_k, K - 1);
    if (err) return err;
    EXPECT_STATUS(plan_next_waypoint(wrong_k, state, &r, &w2), TP_ERR_SIZE_MISMATCH);
    tp_map_free(wrong_k);
  }
  /* a map larger than the planner's N */
  {
    tp_map* big = NULL;
    float feature[512];
    int i;
    memset(feature, 0, sizeof feature);
    EXPECT_STATUS(tp_map_create((int)n_hp + 2, K, 1.0f, &big), TP_OK);
    for (i = 0; i < (int)n_hp + 1; ++i)
      EXPECT_STATUS(tp_map_insert(big, (float)i, 0, 0, K > 0 ? feature : NULL, NULL, NULL, NULL), TP_OK);
    EXPECT_STATUS(plan_next_waypoint(big, state, &r, &w2), TP_ERR_CAPACITY);
    tp_map_free(big);
  }
  tp_map_free(m);
  tp_state_free(policy_state);
  tp_state_free(state);
  tp_model_free(policy);
  tp_model_free(planner);
  return NULL;
}

/* A policy weight file: steps, reset, and bad arguments. */
const char* capi_c_policy(const char* policy_path, int channels, int image, int goal_dim) {
  tp_model* policy = NULL;
  tp_state* s = NULL;
  static float obs[4 * 128 * 128];
  float goal[8] = {2.0f, 1.0f, 0.0f, 0, 0, 0, 0, 0};
  float logits1[4], logits2[4], value1 = 0, value2 = 0;
  tp_action a1, a2;
  int i;
  EXPECT_TRUE(channels * image * image <= 4 * 128 * 128);
  for (i = 0; i < channels * image * image; ++i) obs[i] = (float)((i * 37) % 101) / 100.0f;
  EXPECT_STATUS(tp_model_load_file(policy_path, &policy, NULL, 0), TP_OK);
  EXPECT_TRUE(tp_model_get_kind(policy) == TP_MODEL_POLICY);
  EXPECT_STATUS(tp_state_create(policy, TP_BACKEND_DEFAULT, 1, &s), TP_OK);
  EXPECT_STATUS(tp_policy_step(NULL, obs, goal, &a1, NULL, NULL), TP_ERR_NULL_ARGUMENT);
  EXPECT_STATUS(tp_policy_step(s, NULL, goal, &a1, NULL, NULL), TP_ERR_NULL_ARGUMENT);
  if (goal_dim > 0) {
    EXPECT_STATUS(tp_policy_step(s, obs, NULL, &a1, NULL, NULL), TP_ERR_NULL_ARGUMENT);
    goal[0] = nanf("");
    EXPECT_STATUS(tp_policy_step(s, obs, goal, &a1, NULL, NULL), TP_ERR_NOT_FINITE);
    goal[0] = 2.0f;
  }
  EXPECT_TRUE(tp_state_network_passes(s) == 0);
  EXPECT_STATUS(tp_policy_step(s, obs, goal, &a1, logits1, &value1), TP_OK);
  EXPECT_TRUE(a1 >= TP_ACTION_FORWARD && a1 <= TP_ACTION_STOP);
  /* the recurrent state moves on: a second step differs; after a reset it repeats exactly */
  EXPECT_STATUS(tp_policy_step(s, obs, goal, &a2, logits2, &value2), TP_OK);
  EXPECT_TRUE(memcmp(logits1, logits2, sizeof logits1) != 0);
  EXPECT_STATUS(tp_policy_reset(s), TP_OK);
  EXPECT_STATUS(tp_policy_step(s, obs, goal, &a2, logits2, &value2), TP_OK);
  EXPECT_TRUE(memcmp(logits1, logits2, sizeof logits1) == 0 && value1 == value2 && a1 == a2);
  EXPECT_STATUS(tp_link_encode(s, obs, logits1), TP_ERR_WRONG_MODEL_KIND);
  tp_state_free(s);
  tp_model_free(policy);
  return NULL;
}
