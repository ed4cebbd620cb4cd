#pragma once
/// @file The fields of RunConfig, once: the Python binding's properties, hrc_runtime's
/// flags and usage, and the TOML keys of `hrc run` are all made from this table, so a new
/// field is one entry here (and its member in run.h).

#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "runs/run.h"

namespace hrc::runs {

/// A pointer to one RunConfig member, of one of the types a field may have.
using RunConfigMember =
    std::variant<std::string RunConfig::*, bool RunConfig::*, int RunConfig::*,
                 int64_t RunConfig::*, uint64_t RunConfig::*, double RunConfig::*,
                 selection::Mode RunConfig::*, std::map<std::string, std::string> RunConfig::*>;

/// One RunConfig field as its front ends see it.
struct RunConfigField {
  const char* name;  ///< the member's name; also its Python attribute and TOML key
  RunConfigMember member;
  /// hrc_runtime's option; a bool's option takes no value and sets the opposite of the
  /// default (--reteach, --no-early-stop).
  const char* flag;
  const char* value;  ///< the option's value in the usage ("S", "PATH"; "" for a bool)
  const char* doc;    ///< one line, with the unit

  /// "str", "bool", "int", "float" or "map" (string to string); a selection::Mode is
  /// "str", written as its name.
  const char* type() const;
  /// The default of a RunConfig, as hrc_runtime's usage prints it ("" when empty).
  std::string default_text() const;
};

/// Every RunConfig field, in run.h's order.
const std::vector<RunConfigField>& run_config_fields();

/// The field whose hrc_runtime option is @p flag, or nullptr.
const RunConfigField* field_by_flag(const std::string& flag);

/// Sets a str, int or float field of @p config from an option's text; throws InputError
/// naming the option when the text is not a number of the field's type.
void set_from_text(RunConfig& config, const RunConfigField& field, const std::string& text);

}  // namespace hrc::runs
