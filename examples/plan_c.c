/* plan_c: the C99 example of the topoplan C API.
 *
 *   plan_c GRAPH.json SOURCE TARGET [WEIGHTS.tpw]
 *
 * Builds a topological map from a graph file, then drives a simulated robot from node SOURCE
 * to node TARGET by calling plan_next_waypoint() from wherever it is, printing each waypoint.
 * With WEIGHTS (a planner .tpw) it uses the neural planner, and where the planner's argmax chain
 * loops (plan_next_waypoint() reports it in tp_waypoint.loop) the custom-cost planner chooses the
 * next node (request.fallback); without WEIGHTS, Dijkstra on the custom cost D - lambda log E
 * (eq. 8). LAMBDA from the environment variable TOPOPLAN_LAMBDA (default 5). */
#include <stdio.h>
#include <stdlib.h>

#include "graph_json_c.h"
#include "topoplan.h"

int main(int argc, char** argv) {
  example_graph graph;
  char error[256];
  tp_model* planner = NULL;
  tp_state* state = NULL;
  tp_map* map = NULL;
  tp_plan_request request;
  tp_waypoint w;
  tp_status s;
  int i, source, target, steps, capacity, fallbacks = 0;
  int* looped; /* nodes where the neural chain looped */
  float x, y;

  if (argc < 4) {
    fprintf(stderr, "usage: %s GRAPH.json SOURCE TARGET [PLANNER.tpw]\n", argv[0]);
    return 2;
  }
  printf("topoplan %s (C API, header %s)\n", tp_version_string(), TOPOPLAN_VERSION_STRING);
  if (!tp_version_compatible()) {
    fprintf(stderr, "the topoplan library %s cannot serve a program built against the %s header\n",
            tp_version_string(), TOPOPLAN_VERSION_STRING);
    return 1;
  }
  if (example_graph_load(argv[1], &graph, error, sizeof error) != 0) {
    fprintf(stderr, "%s\n", error);
    return 1;
  }
  source = atoi(argv[2]);
  target = atoi(argv[3]);
  if (source < 0 || source >= graph.n || target < 0 || target >= graph.n) {
    fprintf(stderr, "SOURCE and TARGET must be nodes 0..%d\n", graph.n - 1);
    example_graph_free(&graph);
    return 2;
  }

  /* 1. the planner (optional) and its per-thread state */
  capacity = graph.n;
  if (argc > 4) {
    int64_t n = 0, use_visual = 0;
    s = tp_model_load_file(argv[4], &planner, error, sizeof error);
    if (s != TP_OK) {
      fprintf(stderr, "cannot load %s: %s: %s\n", argv[4], tp_status_string(s), error);
      example_graph_free(&graph);
      return 1;
    }
    tp_model_hparam(planner, "N", &n);
    tp_model_hparam(planner, "use_visual", &use_visual);
    capacity = (int)n;
    if (use_visual && graph.features == NULL) {
      fprintf(stderr, "this planner needs node features; the graph has none\n");
      tp_model_free(planner);
      example_graph_free(&graph);
      return 1;
    }
    s = tp_state_create(planner, TP_BACKEND_DEFAULT, 1, &state);
    if (s != TP_OK) {
      fprintf(stderr, "cannot create a planner state: %s\n", tp_status_string(s));
      tp_model_free(planner);
      example_graph_free(&graph);
      return 1;
    }
    if (!use_visual) graph.feature_dim = 0;
  }

  /* 2. the map: insert nodes in order, giving each its edge probabilities to earlier nodes */
  s = tp_map_create(capacity < graph.n ? graph.n : capacity, graph.feature_dim, 1.0f, &map);
  if (s != TP_OK) {
    fprintf(stderr, "cannot create the map: %s\n", tp_status_string(s));
    return 1;
  }
  for (i = 0; i < graph.n; ++i) {
    float* to = (float*)malloc(sizeof(float) * (size_t)(i + 1));
    float* from = (float*)malloc(sizeof(float) * (size_t)(i + 1));
    int j, slot;
    for (j = 0; j < i; ++j) {
      to[j] = graph.probabilities[i * graph.n + j];
      from[j] = graph.probabilities[j * graph.n + i];
    }
    s = tp_map_insert(map, graph.positions[2 * i], graph.positions[2 * i + 1], 0.0f,
                      graph.feature_dim ? graph.features + (size_t)i * (size_t)graph.feature_dim : NULL, to, from,
                      &slot);
    free(to);
    free(from);
    if (s != TP_OK) {
      fprintf(stderr, "node %d rejected: %s: %s\n", i, tp_status_string(s), tp_map_errmsg(map));
      return 1;
    }
  }
  printf("map: %d nodes, planner: %s\n", tp_map_size(map), planner ? "neural" : "custom cost D - lambda log E");

  /* 3. drive: ask for the next waypoint from the current position until the target */
  request = tp_plan_request_default();
  request.planner = planner ? TP_PLANNER_NEURAL : TP_PLANNER_CUSTOM_COST;
  request.fallback = planner ? TP_FALLBACK_CUSTOM_COST : TP_FALLBACK_NONE;
  request.lambda = getenv("TOPOPLAN_LAMBDA") ? (float)atof(getenv("TOPOPLAN_LAMBDA")) : 5.0f;
  request.target_node = target;
  request.current_node = -1; /* plan from a position: the nearest node */
  x = graph.positions[2 * source];
  y = graph.positions[2 * source + 1];
  looped = (int*)malloc(sizeof(int) * (size_t)(2 * graph.n));
  printf("path: %d", source);
  for (steps = 0; steps < 2 * graph.n; ++steps) {
    request.x = x;
    request.y = y;
    s = plan_next_waypoint(map, state, &request, &w);
    if (s != TP_OK) {
      printf("\nplanning failed: %s: %s\n", tp_status_string(s), tp_map_errmsg(map));
      break;
    }
    if (w.current_node == w.target_node) break;
    if (w.next_node == w.current_node) {
      printf("  (stuck: node %d is its own next hop)", w.current_node);
      break;
    }
    printf(" -> %d", w.next_node);
    if (w.loop) looped[fallbacks++] = w.current_node;
    x = w.x; /* a local policy would drive there; here the robot arrives exactly */
    y = w.y;
  }
  printf("\n");
  if (fallbacks > 0) {
    printf("the neural planner's argmax chain loops from node(s)");
    for (i = 0; i < fallbacks; ++i) printf(" %d", looped[i]);
    printf(": the custom-cost planner chose the next node there\n");
  }
  printf("%s after %d waypoints\n", w.current_node == target ? "reached the target" : "did not reach the target", steps);
  free(looped);
  tp_map_free(map);
  tp_state_free(state);
  tp_model_free(planner);
  example_graph_free(&graph);
  return s == TP_OK && w.current_node == target ? 0 : 1;
}
