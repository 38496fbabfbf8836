// Seeded procedural apartments: a rectangle split into rooms (binary space partition, with
// corridors), joined by doors along a random spanning tree of the room adjacency plus a few
// loops, furnished with obstacles low enough to see over (beds, tables, sofas) and tall ones
// (wardrobes, shelves, fridges), and dressed per room (wall, floor and ceiling materials drawn
// from small pools so patterns repeat across rooms as in real homes; posters and rugs that
// make places recognisable). Same seed and parameters: the identical world on every machine.
#pragma once

#include <cstdint>

#include "sim/world.h"
#include "topoplan/core/error.h"

namespace tp::sim {

enum RoomType : int { kCorridor = 0, kLiving, kBedroom, kKitchen, kBathroom, kOffice, kRoomTypeCount };

struct ApartmentParams {
  float min_size = 7.0f, max_size = 12.0f;  // side lengths of the apartment, metres
  int min_rooms = 4, max_rooms = 8;
  float clutter = 0.6f;            // 0 = empty rooms, 1 = full furniture lists
  float corridor_prob = 0.35f;     // chance that a large split becomes a corridor
  float loop_prob = 0.3f;          // chance of an extra door between adjacent rooms
  float door_width = 0.9f;
  float ceiling = 2.5f;
  float resolution = 0.1f;         // occupancy grid cell, metres
  int posters_per_room = 2;
  // Furniture never disconnects rooms for a robot of this radius.
  float clearance_radius = 0.25f;
};

// Checks the parameters; TP_ERR_INVALID_ARGUMENT with a detail naming the bad field.
Status validate(const ApartmentParams& p, ErrorDetail* detail);

// Builds a finalized world (grid, rooms, materials, faces, blocks). `out` is untouched on error.
Status generate_apartment(const ApartmentParams& p, uint64_t seed, World* out, ErrorDetail* detail);

// Assigns deterministic materials (from `seed`) to rooms of a world whose grid and rooms are
// set, builds faces and finalizes. Used for floor plans.
void dress_world(World* w, uint64_t seed, int posters_per_room);

}  // namespace tp::sim
