#pragma once
/// The inequality rows A w <= b of a flat rectangular surface contact (a pad pressing the object),
/// on the wrench w that the PAD APPLIES ON THE OBJECT, expressed in the pad frame at the pad
/// centre: x, y along the pad's sides (half sizes half_x, half_y), z the normal pointing into the
/// object. [Caron 2015] (docs/references.md) give the contact wrench cone of such a pad in closed
/// form; the rows below are derived here from the same model.
///
/// Model: the pad touches at its four corners p_i = (s_x X, s_y Y, 0), s_x, s_y in {-1, +1},
/// X = half_x, Y = half_y, each with a force f_i = (a_i, b_i, n_i) in the linear friction pyramid
///   |a_i| <= mu n_i,   |b_i| <= mu n_i   (hence n_i >= 0),
/// the 4-sided pyramid whose edges (+-mu, +-mu, 1) reach OUTSIDE the Coulomb cone |t| <= mu n (by
/// up to a factor sqrt 2 along the diagonals), not the inscribed one of half width mu / sqrt 2.
/// A pressure distribution over the rectangle with its tangential traction in the same pyramid
/// gives the same set of wrenches (each area element is a convex combination of the corners). The
/// wrench at the centre, m = sum p_i x f_i:
///   f = sum f_i,   m_x = Y sum s_y n_i,   m_y = -X sum s_x n_i,
///   m_z = X sum s_x b_i - Y sum s_y a_i.
///
/// Spatial rows (w = (f_x, f_y, f_z, m_x, m_y, m_z), 6 columns), U w <= 0 with 16 rows, then the
/// normal-force bounds:
///   rows 0-3   friction:           +-f_x <= mu f_z,  +-f_y <= mu f_z
///   rows 4-7   centre of pressure: +-m_x <= Y f_z,   +-m_y <= X f_z
///   rows 8-11  torsion, upper:     m_z <= mu (X + Y) f_z - |Y f_x + mu m_x| - |X f_y + mu m_y|
///              (4 rows: s1 (Y f_x + mu m_x) + s2 (X f_y + mu m_y) + m_z - mu (X + Y) f_z <= 0,
///               (s1, s2) = (+,+), (+,-), (-,+), (-,-))
///   rows 12-15 torsion, lower:     m_z >= -mu (X + Y) f_z + |Y f_x - mu m_x| + |X f_y - mu m_y|
///              (4 rows: s1 (Y f_x - mu m_x) + s2 (X f_y - mu m_y) - m_z - mu (X + Y) f_z <= 0)
///   row 16     normal force min:   -f_z <= -f_min
///   row 17     normal force max:   f_z <= f_max (only when f_max is finite)
/// Derivation (the rows are exactly the set of wrenches of the corner model, not an
/// approximation of it). Given (f_z, m_x, m_y), the corner normals n_i >= 0 exist iff the
/// right/left sums N_+- = sum_{s_x = +-1} n_i = (f_z -+ m_y / X) / 2 and the top/bottom sums
/// M_+- = (f_z +- m_x / Y) / 2 are >= 0 (a 2 x 2 table with nonnegative margins has a nonnegative
/// filling): the centre-of-pressure rows. The a_i and b_i are independent given the n_i, and only
/// their side totals matter: B_+- = sum_{s_x = +-1} b_i ranges over |B_+-| <= mu N_+- with
/// B_+ + B_- = f_y, so X (B_+ - B_-) covers exactly [-(mu X f_z - |X f_y - mu m_y|),
/// mu X f_z - |X f_y + mu m_y|] (non-empty iff |f_y| <= mu f_z and the centre-of-pressure rows
/// hold); likewise -Y (A_+ - A_-) over the top/bottom totals A_+- of the a_i covers
/// [-(mu Y f_z - |Y f_x - mu m_x|), mu Y f_z - |Y f_x + mu m_x|] when |f_x| <= mu f_z. m_z is
/// their sum: the torsion rows, with the friction rows for the two intervals to be non-empty.
///
/// Planar rows (w = (f_t, f_n, m), 3 columns: tangential force, normal force, moment about the
/// axis normal to the plane, at the pad centre): the pad is the segment of half length half_x
/// along the tangent with a force in |f_t,i| <= mu f_n,i at each end point; half_y is unused.
///   rows 0-1 friction:           +-f_t <= mu f_n
///   rows 2-3 centre of pressure: +-m <= X f_n
///   row 4    normal force min:   -f_n <= -f_min
///   row 5    normal force max:   f_n <= f_max (only when f_max is finite)
/// Both rows of a pair are symmetric in m, so the rows do not depend on the sign convention of
/// the moment axis (t x n or n x t).
///
/// Frames: the rows are unchanged by (f_x, m_x) -> (-f_x, -m_x), by (f_y, m_y) -> (-f_y, -m_y)
/// (friction and centre-of-pressure rows map to themselves, torsion rows to each other), so a
/// wrench expressed by dot products in the left-handed axes (e1, e2, -e) of the second pad of a
/// grasp satisfies them iff it does in the right-handed (e1, -e2, -e).
///
/// The rows are in physical units (N and N m) and are not normalised: a caller that reports
/// distances to the bounds scales them itself.

#include "bimanual/task_space.hpp"

#include <Eigen/Core>

#include <limits>

namespace bimanual {

/// A flat rectangular pad with Coulomb friction (linear pyramids, see above) and bounds on the
/// normal force. SI units.
struct SurfaceContact {
  double mu = 0.6;        ///< friction coefficient [-], >= 0
  double half_x = 0.02;   ///< half size along the pad's x axis [m], > 0
  double half_y = 0.02;   ///< half size along the pad's y axis [m], > 0 (unused in the plane)
  double f_min = 0.0;     ///< lower bound on the normal force [N], >= 0
  double f_max = std::numeric_limits<double>::infinity();  ///< upper bound [N], > f_min; may be +inf

  /// Throws InvalidArgument (errors.hpp) naming the field as `name`.field, the expected and the
  /// received value: mu finite and >= 0; half_x, half_y finite and > 0; f_min finite and >= 0;
  /// f_max > f_min (+inf allowed); every finite value of magnitude <= kInputBound (status.hpp);
  /// mu <= 100 and half sizes <= 100 m (physical ranges: beyond them the rows lose their
  /// meaning in rounding).
  void validate(const char* name) const;
};

/// Number of rows of surfaceContactInequalities: spatial 17, planar 5, plus one when f_max is
/// finite.
int surfaceContactRowCount(TaskSpace space, const SurfaceContact& c);

/// The rows A w <= b of the contact (see the file comment for their order and meaning), with
/// A (surfaceContactRowCount x taskDimension(space)) and b (surfaceContactRowCount) written in
/// full. Throws InvalidArgument when A or b has the wrong shape or `c` fails validate("contact").
/// Allocates nothing (except in the message of an exception).
void surfaceContactInequalities(TaskSpace space, const SurfaceContact& c,
                                Eigen::Ref<Eigen::MatrixXd> A, Eigen::Ref<Eigen::VectorXd> b);

/// What row `row` of surfaceContactInequalities bounds: "friction", "centre of pressure",
/// "torsion" (spatial only), "normal force min" or "normal force max"; "" for a row index no
/// contact of this task space has (negative, or >= 18 spatial, >= 6 planar). A static string, for
/// reports of binding constraints.
const char* surfaceContactRowName(TaskSpace space, int row);

}  // namespace bimanual
