#!/usr/bin/env python3
"""Writes apartment.json: a hand-made 12-node topological graph of a small apartment.

Layout (metres, x to the right, y up; walls implied by the rooms):
  hall      x 0-3,  y 0-3   nodes 0, 1      corridor  x 3-10, y 2-3.5  nodes 2, 3, 4
  living    x 0-6,  y 3.5-8 nodes 5, 6      kitchen   x 6-10, y 3.5-8  nodes 7, 8
  bedroom   x 5-10, y 0-2   nodes 9, 10     bathroom  x 3-5,  y 0-2    node 11
Doors: hall-living (x 1-2 at y 3.5), living-kitchen (y 6-7 at x 6), corridor-kitchen
(x 6-7 at y 3.5), corridor-bedroom (x 8-9 at y 2), corridor-bathroom (x 3.5-4.5 at y 2);
the hall opens onto the corridor.

ground_truth_adjacency (E*) joins nodes in line of sight through free space. edge_probabilities
(E) are what an imperfect f_link might say: high on most true edges, but the living-kitchen door
6-7 is underestimated (0.35), and some absent edges get credible probabilities, the bedroom to
bathroom wall 10-11 even above 0.5 (a trap for the threshold planner). The diagonal is 1.

features: K = 64 (the embedded planner's K), a deterministic per-room pattern plus a per-node
variation (no randomness): f_i[k] = cos(2.3 r (k+1) + r) + 0.3 sin(1.7 (i+1) (k+1)), r = room.
"""
import json
import math
import os

positions = [[1.0, 1.0], [2.2, 2.2], [4.0, 2.8], [6.5, 2.8], [9.0, 2.8], [1.5, 5.0],
             [3.5, 6.5], [7.0, 6.5], [8.5, 7.0], [8.0, 1.0], [6.0, 0.8], [4.0, 1.0]]
headings = [0.0, 0.8, 0.0, 0.0, 3.14, 1.57, 0.0, 0.0, 1.57, -1.57, 3.14, -1.57]
rooms = [0, 0, 1, 1, 1, 2, 2, 3, 3, 4, 4, 5]  # hall, corridor, living, kitchen, bedroom, bathroom
n = len(positions)

true_edges = {(0, 1): 0.95, (1, 2): 0.85, (0, 2): 0.6, (2, 3): 0.9, (3, 4): 0.9, (2, 4): 0.7,
              (1, 5): 0.8, (5, 6): 0.9, (6, 7): 0.35, (7, 8): 0.9, (3, 7): 0.75, (4, 9): 0.7,
              (9, 10): 0.95, (2, 11): 0.8}
false_edges = {(10, 11): 0.55, (2, 5): 0.4, (6, 2): 0.3, (8, 4): 0.25, (3, 10): 0.45,
               (5, 0): 0.2, (6, 3): 0.15}

E = [[0.05] * n for _ in range(n)]
A = [[0] * n for _ in range(n)]
for i in range(n):
    E[i][i] = 1.0
    A[i][i] = 1
for (i, j), p in true_edges.items():
    E[i][j] = p
    E[j][i] = round(max(0.0, p - 0.05), 2)  # f_link is not symmetric
    A[i][j] = A[j][i] = 1
for (i, j), p in false_edges.items():
    E[i][j] = E[j][i] = p

K = 64
features = [[round(math.cos(2.3 * rooms[i] * (k + 1) + rooms[i]) + 0.3 * math.sin(1.7 * (i + 1) * (k + 1)), 4)
             for k in range(K)] for i in range(n)]


def row(values):
    return "[" + ", ".join(json.dumps(v) for v in values) + "]"


def matrix(rows):
    return "[\n" + ",\n".join("    " + row(r) for r in rows) + "\n  ]"


text = "{\n"
text += '  "format": "topoplan-graph",\n  "version": 1,\n  "name": "apartment",\n'
text += '  "positions": ' + matrix(positions) + ",\n"
text += '  "headings": ' + row(headings) + ",\n"
text += '  "edge_probabilities": ' + matrix(E) + ",\n"
text += '  "features": ' + matrix(features) + ",\n"
text += '  "ground_truth_adjacency": ' + matrix(A) + ",\n"
text += '  "metadata": {"rooms": ["hall", "corridor", "living", "kitchen", "bedroom", "bathroom"], "node_rooms": ' + row(rooms) + ', "generator": "examples/graphs/make_apartment.py"}\n'
text += "}\n"
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "apartment.json"), "w") as f:
    f.write(text)
