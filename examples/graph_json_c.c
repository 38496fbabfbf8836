#include "graph_json_c.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* reads numbers of a (possibly nested) JSON array starting at *p == '['; counts the rows of
 * the outer array and the numbers in total */
static int parse_number_array(const char** p, float** out, int* rows, int* total) {
  const char* s = *p;
  int depth = 0, count = 0, capacity = 256, outer = 0;
  float* values = (float*)malloc(sizeof(float) * (size_t)capacity);
  if (values == NULL) return -1;
  if (*s != '[') { free(values); return -1; }
  do {
    if (*s == '[') {
      depth++;
      if (depth == 2) outer++;
      s++;
    } else if (*s == ']') {
      depth--;
      s++;
    } else if (*s == ',' || *s == ' ' || *s == '\n' || *s == '\r' || *s == '\t') {
      s++;
    } else {
      char* end = NULL;
      double v = strtod(s, &end);
      if (end == s) { free(values); return -1; }
      if (count == capacity) {
        float* grown;
        capacity *= 2;
        grown = (float*)realloc(values, sizeof(float) * (size_t)capacity);
        if (grown == NULL) { free(values); return -1; }
        values = grown;
      }
      values[count++] = (float)v;
      s = end;
    }
  } while (depth > 0 && *s != '\0');
  if (depth != 0) { free(values); return -1; }
  *p = s;
  *out = values;
  *rows = outer;
  *total = count;
  return 0;
}

static const char* find_key(const char* text, const char* key) {
  char quoted[64];
  const char* at;
  snprintf(quoted, sizeof quoted, "\"%s\"", key);
  at = strstr(text, quoted);
  if (at == NULL) return NULL;
  at += strlen(quoted);
  while (*at == ' ' || *at == ':' || *at == '\n' || *at == '\t' || *at == '\r') at++;
  return at;
}

int example_graph_load(const char* path, example_graph* g, char* error, size_t error_size) {
  FILE* f = fopen(path, "rb");
  long size;
  char* text;
  const char* p;
  int rows = 0, total = 0;
  memset(g, 0, sizeof *g);
  if (f == NULL) { snprintf(error, error_size, "cannot open %s", path); return -1; }
  fseek(f, 0, SEEK_END);
  size = ftell(f);
  fseek(f, 0, SEEK_SET);
  text = (char*)malloc((size_t)size + 1);
  if (text == NULL || fread(text, 1, (size_t)size, f) != (size_t)size) {
    fclose(f);
    free(text);
    snprintf(error, error_size, "cannot read %s", path);
    return -1;
  }
  fclose(f);
  text[size] = '\0';
  p = find_key(text, "positions");
  if (p == NULL || parse_number_array(&p, &g->positions, &rows, &total) != 0 || total != 2 * rows || rows < 1) {
    snprintf(error, error_size, "%s: \"positions\" must be [[x, y], ...]", path);
    free(text);
    example_graph_free(g);
    return -1;
  }
  g->n = rows;
  p = find_key(text, "edge_probabilities");
  if (p == NULL || parse_number_array(&p, &g->probabilities, &rows, &total) != 0 || rows != g->n ||
      total != g->n * g->n) {
    snprintf(error, error_size, "%s: \"edge_probabilities\" must be %d x %d", path, g->n, g->n);
    free(text);
    example_graph_free(g);
    return -1;
  }
  p = find_key(text, "features");
  if (p != NULL) {
    if (parse_number_array(&p, &g->features, &rows, &total) != 0 || rows != g->n || total % g->n != 0) {
      snprintf(error, error_size, "%s: \"features\" must be %d rows of equal length", path, g->n);
      free(text);
      example_graph_free(g);
      return -1;
    }
    g->feature_dim = total / g->n;
  }
  free(text);
  return 0;
}

void example_graph_free(example_graph* g) {
  free(g->positions);
  free(g->probabilities);
  free(g->features);
  memset(g, 0, sizeof *g);
}
