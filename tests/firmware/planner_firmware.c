/* The firmware test's program: the same C99 source runs on the host and on Cortex-M4 (QEMU's
 * MPS2 AN386 board), and tools/check-cortexm.sh compares their output line by line. It loads an
 * int8 planner from a constant array (flash on the board), plans on a fixed 16-node map through
 * the C API (every node's next hop toward each target, then plan_next_waypoint() from one
 * corner to the other), and prints the results. Lines starting with '#' describe the platform
 * (sizes, allocations) and are not compared. On the board, allocations are counted after init
 * (alloc_count.c): a nonzero count fails the run. Exit status 0 on success. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "topoplan.h"

extern const unsigned char topoplan_firmware_weights[];
extern const unsigned long topoplan_firmware_weights_size;
/* heap allocations so far, or -1 where they are not counted (alloc_count.c) */
long firmware_allocations(void);
/* heap bytes in use, or -1 where not measured */
long firmware_heap_bytes(void);

enum { kSide = 4, kNodes = kSide * kSide };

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

static int check(tp_status s, const char* what, const char* detail) {
  if (s == TP_OK) return 0;
  printf("error: %s: %s%s%s\n", what, tp_status_string(s), detail != NULL && detail[0] ? ": " : "",
         detail != NULL ? detail : "");
  return 1;
}

int main(void) {
  char detail[256] = "";
  tp_model* model = NULL;
  tp_state* state = NULL;
  tp_map* map = NULL;
  int64_t n_cap = 0, steps = 0;
  float probs_to[kNodes], probs_from[kNodes];
  int next_hop[kNodes];
  int i, j, t;
  long allocations_after_init;
  void* memory;
  void* aligned;
  size_t bytes;
  tp_plan_request request;
  tp_waypoint waypoint;

  printf("topoplan %s firmware test\n", tp_version_string());
  if (check(tp_model_load_buffer(topoplan_firmware_weights, (size_t)topoplan_firmware_weights_size, &model,
                                 detail, sizeof detail), "load", detail)) return 1;
  tp_model_hparam(model, "N", &n_cap);
  tp_model_hparam(model, "steps", &steps);
  bytes = tp_model_state_bytes(model);
  printf("planner: N %d, %d steps\n", (int)n_cap, (int)steps);
  printf("# weights: %lu bytes (flash); state: %lu bytes\n", topoplan_firmware_weights_size, (unsigned long)bytes);
  /* the state's memory: one block at init, 64-byte aligned by hand (C99 has no aligned_alloc) */
  memory = malloc(bytes + 63);
  if (memory == NULL) { printf("error: no memory for the state\n"); return 1; }
  aligned = (void*)(((uintptr_t)memory + 63) / 64 * 64);
  if (check(tp_state_create_in(model, TP_BACKEND_DEFAULT, aligned, bytes, &state), "state", "")) return 1;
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
    printf("# heap in use after init: %ld bytes (the state's %lu included; the rest: the model's integer tables, "
           "the map)\n", firmware_heap_bytes(), (unsigned long)bytes + 63);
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
  if (allocations_after_init >= 0) {
    const long during = firmware_allocations() - allocations_after_init;
    printf("# heap allocations while planning: %ld\n", during);
    if (during != 0) { printf("error: planning allocated\n"); return 1; }
  } else {
    printf("# heap allocations are counted on the board only (the host suite: CApi.NoAllocationInPlanNextWaypoint)\n");
  }
  tp_map_free(map);
  tp_state_free(state);
  tp_model_free(model);
  free(memory);
  printf("done\n");
  return 0;
}
