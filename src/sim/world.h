// The simulated world: a 10 cm occupancy grid (the ground truth for motion, geodesics and line
// of sight) plus the textured polygons the rasterizer draws, both built from the same cells so
// that what the robot sees is what it collides with.
//
// Frames: world x east, y north, z up, metres. Grid cell (i, j) covers
// [origin_x + i*res, origin_x + (i+1)*res) x [origin_y + j*res, ...). Index = j*width + i.
#pragma once

#include <cstdint>
#include <vector>

#include "topoplan/core/error.h"

namespace tp::sim {

// What a cell holds. Low obstacles (beds, tables) block motion but not sight; tall ones
// (wardrobes, shelves) block both, like walls, but do not reach the ceiling.
enum CellKind : uint8_t { kFree = 0, kWall = 1, kLow = 2, kTall = 3 };

inline bool blocks_motion(uint8_t kind) { return kind != kFree; }
inline bool blocks_sight(uint8_t kind) { return kind == kWall || kind == kTall; }

struct Grid {
  int width = 0, height = 0;
  float resolution = 0.1f;
  float origin_x = 0.0f, origin_y = 0.0f;
  std::vector<uint8_t> kind;     // CellKind per cell
  std::vector<float> top;        // obstacle top height in metres (walls: ceiling)
  std::vector<int16_t> room;     // room id per cell, -1 for walls / none
  std::vector<uint16_t> material;// obstacle material (obstacle cells only)

  void resize(int w, int h, float res);
  int index(int i, int j) const { return j * width + i; }
  bool in_bounds(int i, int j) const { return i >= 0 && j >= 0 && i < width && j < height; }
  // Cell of a point (may be out of bounds).
  void cell_of(float x, float y, int* i, int* j) const;
  float center_x(int i) const { return origin_x + (float(i) + 0.5f) * resolution; }
  float center_y(int j) const { return origin_y + (float(j) + 0.5f) * resolution; }
  // Kind at a point; outside the grid counts as wall.
  uint8_t kind_at(float x, float y) const;
};

// Procedural texture patterns (32x32 texels, tiled).
enum class Pattern : uint8_t {
  kPlain, kStripesU, kStripesV, kChecker, kBricks, kPlanks, kTiles, kDots, kPoster, kWave
};

struct MaterialDesc {
  Pattern pattern = Pattern::kPlain;
  uint8_t a[3] = {200, 200, 200};  // main colour
  uint8_t b[3] = {100, 100, 100};  // second colour (lines, stripes, dots)
  uint64_t seed = 0;               // noise and poster layout
};

constexpr int kTexSize = 32;   // texels per side, power of two
constexpr int kTexMask = kTexSize - 1;

// One convex planar polygon (triangle or quad), one-sided: visible from the side its normal
// points to. Texture coordinates are affine in world position, in texels:
// u = dot(u_coef.xyz, p) + u_coef[3], same for v.
struct Face {
  float v[4][3];
  uint8_t nverts = 4;
  uint8_t occluder = 0;  // a floor-to-ceiling wall: hides everything behind it at every height
  uint16_t texture = 0;  // index into World::textures (shade variant included)
  int16_t room = -1;
  // faces with the same texture and texture mapping share a group and shade identically (the
  // renderer gives them one id, so its shading runs are longer); set by World::finalize
  uint32_t shading_group = 0;
  float normal[3];
  float d;  // plane: dot(normal, p) = d
  float u_coef[4], v_coef[4];
};

// Faces grouped by 4 m blocks, for frustum culling and near-to-far drawing order.
struct FaceBlock {
  float x0, y0, x1, y1;  // 2D bounds of the faces' footprints
  uint32_t first, count;
};

struct Room {
  float x0, y0, x1, y1;  // bounding box in metres
  int type = 0;          // RoomType of the generator (0 for floor plans)
  uint16_t wall_material = 0, floor_material = 0, ceiling_material = 0;
};

struct World {
  Grid grid;
  float ceiling = 2.5f;
  std::vector<Room> rooms;
  std::vector<MaterialDesc> materials;
  // 2 textures per material: full brightness and a darker one for x-facing walls
  std::vector<uint32_t> texels;  // RGBA8 (byte order R, G, B, A), kTexSize^2 per texture
  std::vector<Face> faces;       // sorted by block after finalize()
  std::vector<FaceBlock> blocks;
  uint32_t num_shading_groups = 0;
  uint64_t seed = 0;

  int num_textures() const { return int(texels.size() / (kTexSize * kTexSize)); }
  // Adds a material and its textures; returns the material id.
  uint16_t add_material(const MaterialDesc& desc);
  static uint16_t texture_of(uint16_t material, int shade) { return uint16_t(material * 2 + shade); }

  // Adds a convex planar polygon (3 or 4 vertices, counter-clockwise seen from the visible
  // side). Texture axes: u = dot(u_axis, p - origin) * texels_per_m_u, likewise v.
  // Returns false (and adds nothing) for degenerate input.
  bool add_polygon(const float (*verts)[3], int n, uint16_t texture, const float u_axis[3],
                   const float v_axis[3], const float origin[3], float texels_u, float texels_v,
                   int16_t room = -1, bool occluder = false);

  // Builds floor, ceiling, wall and obstacle faces from the grid (rooms and materials must be
  // set), then groups faces into blocks. Decals may be added before finalize().
  void build_faces_from_grid();
  // Sorts faces into blocks; call after the last add_polygon.
  void finalize(float block_size = 4.0f);

  // FNV-1a hash of the grid and the faces: equal worlds hash equal on every machine.
  uint64_t hash() const;
};

// Fills a 32x32 RGBA texture for a material at a brightness factor.
void make_texture(const MaterialDesc& desc, float brightness, uint32_t* out);

}  // namespace tp::sim
