// The "true" stochastic systems the project simulates (docs/systems.md).
//
// Each system is xdot = h(x, u) + eps with h the noise-free ("nominal") dynamics and eps
// additive, independent per component, uniform on [-b_k(x), b_k(x)], drawn fresh at every
// sample. The learner never sees h or b: only data. Where the paper assumes part of the model
// known (quad10d's nominal model), `nominal_known()` says so. Units SI, angles in radians.
//
// Thread safety: systems are immutable after construction; all methods are const and
// reentrant (the random generator is passed in).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "common/rng.h"
#include "system/description.h"

namespace safed {

class TrueSystem {
 public:
  virtual ~TrueSystem() = default;

  virtual std::string name() const = 0;
  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  virtual std::vector<std::string> state_names() const = 0;
  virtual std::vector<std::string> input_names() const = 0;

  // Where data is collected (states), and the admissible input set U.
  virtual Box data_domain() const = 0;
  virtual Box input_set() const = 0;

  // Noise-free dynamics h(x, u) (the mean of xdot).
  virtual Eigen::VectorXd Nominal(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const = 0;

  // Declared noise bound b(x) >= 0, elementwise: |xdot - Nominal(x,u)| <= b(x).
  virtual Eigen::VectorXd NoiseBound(const Eigen::VectorXd& x) const = 0;

  // True if the paper treats Nominal as known to the learner (quad10d).
  virtual bool nominal_known() const { return false; }

  // The system's description (system/description.h): the names, domain and input set above
  // with units, wrapped angles and the position states.
  virtual SystemDescription description() const = 0;

  // True if the simulator takes a terrain (JackalTerrain) that changes its dynamics.
  virtual bool has_terrain() const { return false; }

  // One noise draw, uniform on [-b(x), b(x)] (one Rng word per component, in order).
  Eigen::VectorXd SampleNoise(const Eigen::VectorXd& x, Rng& rng) const;

  // xdot = Nominal(x, u) + SampleNoise(x, rng).
  Eigen::VectorXd SampleXdot(const Eigen::VectorXd& x, const Eigen::VectorXd& u, Rng& rng) const {
    return Nominal(x, u) + SampleNoise(x, rng);
  }

 protected:
  // The description from name(), the names and boxes above and the given units (one per state,
  // one per input), wrapped angle states and position states.
  SystemDescription Describe(const std::vector<std::string>& state_units,
                             const std::vector<std::string>& input_units,
                             const std::vector<int>& angle_indices,
                             const std::vector<int>& position_indices) const;
};

// Jackal terrain: the smooth floor everywhere, the arena with its rough patch, or rough
// everywhere.
enum class JackalTerrain { kSmooth, kMixed, kRough };

// The system names MakeTrueSystem accepts, in a stable order.
std::vector<std::string> TrueSystemNames();

// Throws InputError naming `name` (and the accepted names) if it is unknown.
// `terrain` is used by the jackal only.
std::unique_ptr<TrueSystem> MakeTrueSystem(const std::string& name,
                                           JackalTerrain terrain = JackalTerrain::kMixed);

// The simulator of `name` for a command that needs one (`command`: "execute", "experiment");
// throws InputError located at `where` saying that the system has none when it is not built in.
std::unique_ptr<TrueSystem> MakeSimulatorFor(const std::string& command, const std::string& name,
                                             const std::string& where,
                                             JackalTerrain terrain = JackalTerrain::kMixed);

// Parses "smooth" | "mixed" | "rough"; throws InputError naming `where` otherwise.
JackalTerrain ParseJackalTerrain(const std::string& text, const std::string& where);
std::string JackalTerrainName(JackalTerrain terrain);

}  // namespace safed
