/* A deliberately small reader for topoplan graph JSON files, in C99, for the C example:
 * it extracts the numeric arrays "positions", "edge_probabilities" and "features" (all other
 * keys are skipped). Applications with a JSON library should use that instead. */
#ifndef TOPOPLAN_EXAMPLES_GRAPH_JSON_C_H
#define TOPOPLAN_EXAMPLES_GRAPH_JSON_C_H

#include <stddef.h>

typedef struct example_graph {
  int n;             /* nodes */
  int feature_dim;   /* 0 when the file has no "features" */
  float* positions;  /* n x 2 */
  float* probabilities; /* n x n */
  float* features;   /* n x feature_dim or NULL */
} example_graph;

/* Returns 0 on success; on failure writes a message to `error` and returns -1. */
int example_graph_load(const char* path, example_graph* graph, char* error, size_t error_size);
void example_graph_free(example_graph* graph);

#endif
