// libFuzzer target for the safetensors parser and the network loader: any byte string must
// either parse or be refused with InputError, never read out of bounds (ASan) or hit
// undefined behaviour (UBSan). Built and run by scripts/fuzz (clang with libFuzzer).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/error.h"
#include "models/mlp.h"
#include "models/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const safed::SafetensorsFile file = safed::ParseSafetensors(
        std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
    try {
      const safed::Mlp net = safed::Mlp::FromSafetensors(file, "fuzz");
      (void)net.Forward(Eigen::VectorXd::Zero(net.input_dim()));
    } catch (const safed::InputError&) {
    }
    (void)safed::SerializeSafetensors(file);
  } catch (const safed::InputError&) {
  }
  return 0;
}
