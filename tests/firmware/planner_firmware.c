/* The firmware test's program: the same C99 source runs on the host and on Cortex-M4 (QEMU's
 * MPS2 AN386 board), and tools/check-cortexm.sh compares their output line by line. It loads an
 * int8 planner, link classifier and policy from constant arrays (flash on the board), plans on a
 * fixed 16-node map through the C API (every node's next hop toward each target, then
 * plan_next_waypoint() from one corner to the other), encodes two synthetic RGB-D views and
 * scores their link, steps the policy on a few views, and prints the results (floats as their
 * bits: the integer passes give the same bits everywhere; the link probability, whose sigmoid
 * is libm's, to 4 decimals). Lines starting with '#' describe the platform (sizes, allocations)
 * and are not compared. On the board, allocations are counted after init (alloc_count.c): a
 * nonzero count fails the run. Exit status 0 on success. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "topoplan.h"

extern const unsigned char topoplan_firmware_planner[];
extern const unsigned long topoplan_firmware_planner_size;
extern const unsigned char topoplan_firmware_link[];
extern const unsigned long topoplan_firmware_link_size;
extern const unsigned char topoplan_firmware_policy[];
extern const unsigned long topoplan_firmware_policy_size;
/* heap allocations so far, or -1 where they are not counted (alloc_count.c) */
long firmware_allocations(void);
/* heap bytes in use, or -1 where not measured */
long firmware_heap_bytes(void);

enum { kSide = 4, kNodes = kSide * kSide, kImage = 64, kPixels = kImage * kImage, kMaxFeature = 512 };

/* The map: a 4 x 4 grid of places 2 m apart. Neighbours in a row or a column are linked with
 * probability 0.9, except a wall between columns 1 and 2 in rows 0-2 (0.05: only row 3 passes)
 * and a doubtful door between rows 1 and 2 in column 0 (0.3); a few diagonals at 0.2. */
static float link_probability(int i, int j) {
  const int ri = i / kSide, ci = i % kSide, rj = j / kSide, cj = j % kSide;
  const int dr = ri > rj ? ri - rj : rj - ri, dc = ci > cj ? ci - cj : cj - ci;
  if (dr + dc == 1) {
    if (dr == 0 && (ci + cj) == 3 && ri < 3) return 0.05f;  /* columns 1 | 2 */
    if (dc == 0 && ci == 0 && (ri + rj) == 3) return 0.3f;   /* rows 1 | 2, column 0 */
    return 0.9f;
  }
  if (dr == 1 && dc == 1 && (ri + ci) % 3 == 0) return 0.2f;
  return 0.0f;
}

/* A synthetic RGB-D view (CHW: R, G, B in [0, 1], depth in metres): stripes and a ramp that
 * `seed` shifts. */
static void synthetic_view(int seed, float* obs) {
  int c, y, x;
  for (c = 0; c < 3; ++c) {
    for (y = 0; y < kImage; ++y) {
      for (x = 0; x < kImage; ++x) {
        obs[(c * kImage + y) * kImage + x] = (float)((x * (c + 1) + y * 3 + seed * 7) % 64) / 63.0f;
      }
    }
  }
  for (y = 0; y < kImage; ++y) {
    for (x = 0; x < kImage; ++x) obs[(3 * kImage + y) * kImage + x] = 0.5f + 0.07f * (float)((x + y + seed * 5) % 80);
  }
}

static unsigned long bits(float v) {
  uint32_t u;
  memcpy(&u, &v, sizeof u);
  return (unsigned long)u;
}

static int check(tp_status s, const char* what, const char* detail) {
  if (s == TP_OK) return 0;
  printf("error: %s: %s%s%s\n", what, tp_status_string(s), detail != NULL && detail[0] ? ": " : "",
         detail != NULL ? detail : "");
  return 1;
}

/* A model from a constant array and its state in one malloc'd block (64-byte aligned by hand:
 * C99 has no aligned_alloc), made at init. */
static int load(const char* name, const unsigned char* weights, unsigned long size, tp_model** model,
                tp_state** state, void** memory) {
  char detail[256] = "";
  size_t bytes;
  void* aligned;
  if (check(tp_model_load_buffer(weights, (size_t)size, model, detail, sizeof detail), name, detail)) return 1;
  bytes = tp_model_state_bytes(*model);
  printf("# %s: weights %lu bytes (flash); state %lu bytes\n", name, size, (unsigned long)bytes);
  *memory = malloc(bytes + 63);
  if (*memory == NULL) {
    printf("error: no memory for the %s state\n", name);
    return 1;
  }
  aligned = (void*)(((uintptr_t)*memory + 63) / 64 * 64);
  return check(tp_state_create_in(*model, TP_BACKEND_DEFAULT, aligned, bytes, state), name, "state");
}

int main(void) {
  tp_model *model = NULL, *link = NULL, *policy = NULL;
  tp_state *state = NULL, *link_state = NULL, *policy_state = NULL;
  void *memory = NULL, *link_memory = NULL, *policy_memory = NULL;
  tp_map* map = NULL;
  int64_t n_cap = 0, steps = 0, feature_size = 0;
  float feature[2][kMaxFeature], logits[4], value = 0.0f, probability = 0.0f;
  float* obs = NULL;
  tp_action action = TP_ACTION_STOP;
  float probs_to[kNodes], probs_from[kNodes];
  int next_hop[kNodes];
  int i, j, t;
  long allocations_after_init;
  tp_plan_request request;
  tp_waypoint waypoint;

  printf("topoplan %s firmware test\n", tp_version_string());
  if (load("planner", topoplan_firmware_planner, topoplan_firmware_planner_size, &model, &state, &memory)) return 1;
  if (load("link", topoplan_firmware_link, topoplan_firmware_link_size, &link, &link_state, &link_memory)) return 1;
  if (load("policy", topoplan_firmware_policy, topoplan_firmware_policy_size, &policy, &policy_state,
           &policy_memory)) return 1;
  tp_model_hparam(model, "N", &n_cap);
  tp_model_hparam(model, "steps", &steps);
  tp_model_hparam(link, "K", &feature_size);
  printf("planner: N %d, %d steps\n", (int)n_cap, (int)steps);
  if (feature_size < 1 || feature_size > kMaxFeature) {
    printf("error: link feature size %d outside 1..%d\n", (int)feature_size, (int)kMaxFeature);
    return 1;
  }
  obs = (float*)malloc(sizeof(float) * 4 * kPixels);
  if (obs == NULL) { printf("error: no memory for the views\n"); return 1; }
  if (check(tp_map_create((int)n_cap, 0, 1.0f, &map), "map", "")) return 1;
  for (i = 0; i < kNodes; ++i) {
    for (j = 0; j < i; ++j) {
      probs_to[j] = link_probability(i, j);
      probs_from[j] = link_probability(j, i);
    }
    if (check(tp_map_insert(map, 2.0f * (float)(i % kSide), 2.0f * (float)(i / kSide), 0.0f, NULL, probs_to,
                            probs_from, NULL), "insert", tp_map_errmsg(map))) return 1;
  }
  printf("map: %d nodes\n", tp_map_size(map));
  allocations_after_init = firmware_allocations();
  if (firmware_heap_bytes() >= 0) {
    printf("# heap in use after init: %ld bytes (the three states, the models' integer tables, the map, the "
           "views)\n", firmware_heap_bytes());
  }

  /* every node's next hop toward each target: one network pass per target */
  request = tp_plan_request_default();
  for (t = 0; t < kNodes; ++t) {
    request.target_node = t;
    if (check(tp_planner_plan(map, state, &request, next_hop, NULL, NULL, 0, NULL), "plan",
              tp_map_errmsg(map))) return 1;
    printf("target %2d: next hops", t);
    for (i = 0; i < kNodes; ++i) printf(" %d", next_hop[i]);
    printf("\n");
  }
  /* the robot's call: from node 0 to node 15, hop by hop (each from the cached plan); where the
   * planner's argmax chain cycles, the custom-cost planner chooses (marked 'c') */
  request.target_node = kNodes - 1;
  request.current_node = 0;
  request.fallback = TP_FALLBACK_CUSTOM_COST;
  printf("waypoints 0 -> %d:", kNodes - 1);
  for (i = 0; i < kNodes && request.current_node != request.target_node; ++i) {
    if (check(tp_plan_next_waypoint(map, state, &request, &waypoint), "waypoint", tp_map_errmsg(map))) return 1;
    printf(" %d%s", waypoint.next_node, waypoint.fallback_used == TP_FALLBACK_NONE ? "" : "c");
    request.current_node = waypoint.next_node;
  }
  printf("%s\n", request.current_node == request.target_node ? " (reached)" : " (not reached)");
  printf("network passes: %ld\n", (long)tp_state_network_passes(state));

  /* the link classifier: two views' features (their first 8, as bits, and a sum of all), and
   * the probability that the places 1.5 m apart see each other */
  for (i = 0; i < 2; ++i) {
    float sum = 0.0f;
    synthetic_view(i, obs);
    if (check(tp_link_encode(link_state, obs, feature[i]), "encode", "")) return 1;
    printf("feature %d:", i);
    for (j = 0; j < 8; ++j) printf(" %08lx", bits(feature[i][j]));
    for (j = 0; j < (int)feature_size; ++j) sum += feature[i][j];
    printf(" sum %08lx\n", bits(sum));
  }
  {
    const float pose_i[3] = {0.0f, 0.0f, 0.0f}, pose_j[3] = {1.5f, 0.25f, 0.5f};
    if (check(tp_link_probability(link_state, feature[0], pose_i, feature[1], pose_j, &probability), "link", "")) return 1;
    printf("link probability: %ld / 10000\n", (long)(probability * 10000.0f + 0.5f));
  }
  /* the policy: six steps on changing views and goals (its recurrent state carries over) */
  if (check(tp_policy_reset(policy_state), "policy reset", "")) return 1;
  for (t = 0; t < 6; ++t) {
    const float goal[3] = {3.0f - 0.4f * (float)t, 0.8f, (t % 2 == 0) ? 0.6f : -0.6f};
    synthetic_view(10 + t, obs);
    if (check(tp_policy_step(policy_state, obs, goal, &action, logits, &value), "policy", "")) return 1;
    printf("policy step %d: action %d logits %08lx %08lx %08lx %08lx value %08lx\n", t, (int)action, bits(logits[0]),
           bits(logits[1]), bits(logits[2]), bits(logits[3]), bits(value));
  }
  if (allocations_after_init >= 0) {
    const long during = firmware_allocations() - allocations_after_init;
    printf("# heap allocations while planning, encoding and stepping: %ld\n", during);
    if (during != 0) { printf("error: the integer passes allocated\n"); return 1; }
  } else {
    printf("# heap allocations are counted on the board only (the host suite: CApi.NoAllocationInPlanNextWaypoint)\n");
  }
  tp_map_free(map);
  tp_state_free(state);
  tp_state_free(link_state);
  tp_state_free(policy_state);
  tp_model_free(model);
  tp_model_free(link);
  tp_model_free(policy);
  free(memory);
  free(link_memory);
  free(policy_memory);
  free(obs);
  printf("done\n");
  return 0;
}
