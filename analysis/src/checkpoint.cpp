#include "anemone/analysis/checkpoint.hpp"

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
#include <boost/archive/text_iarchive.hpp>
#include <boost/archive/text_oarchive.hpp>
#include <boost/archive/xml_iarchive.hpp>
#include <boost/archive/xml_oarchive.hpp>
#include <boost/serialization/array_wrapper.hpp>
#include <boost/serialization/nvp.hpp>
#include <boost/serialization/string.hpp>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "anemone/logger/hash.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "anemone/schema/output_file.hpp"

namespace anemone::analysis {

std::string_view to_string(ArchiveFormat format) {
  switch (format) {
    case ArchiveFormat::Binary:
      return "binary";
    case ArchiveFormat::Text:
      return "text";
    case ArchiveFormat::Xml:
      return "xml";
  }
  return "binary";
}

ArchiveFormat parse_archive_format(std::string_view text) {
  if (text == "binary") return ArchiveFormat::Binary;
  if (text == "text") return ArchiveFormat::Text;
  if (text == "xml") return ArchiveFormat::Xml;
  throw Error("unknown checkpoint format '" + std::string(text) +
              "' (expected binary, text or xml)");
}

std::string_view to_string(TrainerKind kind) {
  return kind == TrainerKind::Batch ? "batch" : "online";
}

TrainerKind parse_trainer_kind(std::string_view text) {
  if (text == "batch") return TrainerKind::Batch;
  if (text == "online") return TrainerKind::Online;
  throw Error("unknown trainer '" + std::string(text) + "' (expected batch or online)");
}

DynamicNetwork Checkpoint::network() const {
  DynamicNetwork net(spec);
  net.set_parameters(parameters);
  return net;
}

namespace {

using boost::serialization::make_nvp;

template <class Ar>
constexpr bool kBinary = std::is_same_v<Ar, boost::archive::binary_oarchive> ||
                         std::is_same_v<Ar, boost::archive::binary_iarchive>;

// Sizes are checked before allocation against what the payload can hold (every element takes
// at least one byte in any archive format), so a malformed or relabelled archive (a file of one
// format version read as another: the version is in the header, outside the payload's hash)
// cannot request more memory than its own size.
thread_local std::int64_t g_payload_bytes = std::int64_t{1} << 34;

// Strings, bounded the same way. Boost's binary and text archives store a string as its length
// and its bytes, and resize the string to the length read before reading the bytes, so a
// relabelled archive made Boost allocate a garbage length (found by AddressSanitizer:
// allocation-size-too-big; without it, exabytes throw bad_alloc, but gigabytes are granted by
// overcommit and then written by the resize). Loading reads the length here instead, checks it,
// and reads the bytes as Boost would (the layout, and so every file, is unchanged). The text
// archive's stream is the one decode() gives it (g_text_stream). XML holds no length.
thread_local std::istream* g_text_stream = nullptr;

template <class Ar>
void string_field(Ar& ar, const char* name, std::string& s) {
  if constexpr (Ar::is_saving::value || std::is_same_v<Ar, boost::archive::xml_iarchive>) {
    ar& make_nvp(name, s);
  } else {
    std::size_t n = 0;
    if constexpr (kBinary<Ar>) {
      ar.load_binary(&n, sizeof n);
    } else {
      ar >> n;
      g_text_stream->get();  // the space after the length
    }
    if (n > static_cast<std::size_t>(g_payload_bytes))
      throw Error(std::string("field ") + name + " has an invalid size");
    s.resize(n);
    if (n == 0) return;
    if constexpr (kBinary<Ar>) {
      ar.load_binary(s.data(), n);
    } else if (!g_text_stream->read(s.data(), static_cast<std::streamsize>(n))) {
      throw Error(std::string("field ") + name + " is cut short");
    }
  }
}

// Doubles: raw bytes in binary archives; in text and XML archives the shortest round-trip
// decimal text (Boost's text streams cannot read back "nan" or "inf").
template <class Ar>
void doubles(Ar& ar, const char* name, double* data, std::size_t n) {
  if constexpr (kBinary<Ar>) {
    ar& make_nvp(name, boost::serialization::make_array(data, n));
  } else if constexpr (Ar::is_saving::value) {
    std::string text;
    for (std::size_t i = 0; i < n; ++i) {
      if (i) text += ' ';
      text += format_double(data[i]);
    }
    ar& make_nvp(name, text);
  } else {
    std::string text;
    string_field(ar, name, text);
    std::size_t pos = 0;
    for (std::size_t i = 0; i < n; ++i) {
      while (pos < text.size() && text[pos] == ' ') ++pos;
      std::size_t end = text.find(' ', pos);
      if (end == std::string::npos) end = text.size();
      const auto v = parse_double(std::string_view(text).substr(pos, end - pos));
      if (!v) throw Error(std::string("field ") + name + " holds a malformed number");
      data[i] = *v;
      pos = end;
    }
  }
}

template <class Ar>
void scalar(Ar& ar, const char* name, double& v) {
  doubles(ar, name, &v, 1);
}

// Flags: a binary archive holds a bool as one byte, and Boost loads that byte straight into a
// bool, so a damaged byte (240, found by the model_file fuzzer under UBSan) would be a bool
// that is neither true nor false. Loading reads the byte here and refuses anything but 0 and 1
// (the layout, and so every file, is unchanged).
template <class Ar>
void flag(Ar& ar, const char* name, bool& b) {
  if constexpr (kBinary<Ar> && Ar::is_loading::value) {
    unsigned char byte = 0;
    static_assert(sizeof(bool) == 1, "the binary archive's bool is one byte");
    ar.load_binary(&byte, 1);
    if (byte > 1) throw Error(std::string("field ") + name + " holds an invalid flag");
    b = byte == 1;
  } else {
    ar& make_nvp(name, b);
  }
}

template <class Ar>
void size_field(Ar& ar, const char* name, std::int64_t& n) {
  ar& make_nvp(name, n);
  if (n < 0 || n > g_payload_bytes)
    throw Error(std::string("field ") + name + " has an invalid size");
}

template <class Ar>
void matrix(Ar& ar, const char* name, Matrix& m) {
  std::int64_t rows = m.rows(), cols = m.cols();
  size_field(ar, (std::string(name) + "_rows").c_str(), rows);
  size_field(ar, (std::string(name) + "_cols").c_str(), cols);
  if (cols > 0 && rows > g_payload_bytes / cols)
    throw Error(std::string("field ") + name + " has an invalid size");
  if constexpr (Ar::is_loading::value) m.resize(rows, cols);
  doubles(ar, name, m.data(), static_cast<std::size_t>(m.size()));
}

template <class Ar>
void vector(Ar& ar, const char* name, Vector& v) {
  std::int64_t n = v.size();
  size_field(ar, (std::string(name) + "_size").c_str(), n);
  if constexpr (Ar::is_loading::value) v.resize(n);
  doubles(ar, name, v.data(), static_cast<std::size_t>(v.size()));
}

template <class Ar>
void std_doubles(Ar& ar, const char* name, std::vector<double>& v) {
  std::int64_t n = static_cast<std::int64_t>(v.size());
  size_field(ar, (std::string(name) + "_size").c_str(), n);
  if constexpr (Ar::is_loading::value) v.resize(static_cast<std::size_t>(n));
  doubles(ar, name, v.data(), v.size());
}

template <class Ar>
void vectors(Ar& ar, const char* name, std::vector<Vector>& vs) {
  std::int64_t n = static_cast<std::int64_t>(vs.size());
  size_field(ar, (std::string(name) + "_count").c_str(), n);
  if constexpr (Ar::is_loading::value) vs.resize(static_cast<std::size_t>(n));
  for (Vector& v : vs) vector(ar, name, v);
}

template <class Ar>
void ints(Ar& ar, const char* name, std::vector<int>& v) {
  std::int64_t n = static_cast<std::int64_t>(v.size());
  size_field(ar, (std::string(name) + "_size").c_str(), n);
  if constexpr (Ar::is_loading::value) v.resize(static_cast<std::size_t>(n));
  for (int& x : v) ar& make_nvp(name, x);
}

template <class Ar, class E>
void enumeration(Ar& ar, const char* name, E& e) {
  int v = static_cast<int>(e);
  ar& make_nvp(name, v);
  e = static_cast<E>(v);
}

template <class Ar>
void channels(Ar& ar, const char* name, std::vector<ChannelInfo>& cs) {
  std::int64_t n = static_cast<std::int64_t>(cs.size());
  size_field(ar, (std::string(name) + "_count").c_str(), n);
  if constexpr (Ar::is_loading::value) cs.resize(static_cast<std::size_t>(n));
  for (ChannelInfo& c : cs) {
    string_field(ar, "name", c.name);
    string_field(ar, "unit", c.unit);
    flag(ar, "is_angle", c.is_angle);
  }
}

template <class Ar>
void transfer(Ar& ar, Checkpoint& c, int version = kCheckpointFormatVersion) {
  // Architecture.
  ar& make_nvp("inputs", c.spec.inputs);
  std::int64_t layers = static_cast<std::int64_t>(c.spec.layers.size());
  size_field(ar, "layer_count", layers);
  if constexpr (Ar::is_loading::value) c.spec.layers.resize(static_cast<std::size_t>(layers));
  auto layer = [&](LayerSpec& l) {
    ar& make_nvp("neurons", l.neurons);
    ar& make_nvp("P", l.P);
    ar& make_nvp("Q", l.Q);
    enumeration(ar, "activation", l.activation);
    flag(ar, "bias", l.bias);
    flag(ar, "single_input", l.single_input);
  };
  for (LayerSpec& l : c.spec.layers) layer(l);
  if (version >= 3) {  // the linear bypass stack (train --init linear)
    std::int64_t bypass = static_cast<std::int64_t>(c.spec.bypass.size());
    size_field(ar, "bypass_layer_count", bypass);
    if constexpr (Ar::is_loading::value) c.spec.bypass.resize(static_cast<std::size_t>(bypass));
    for (LayerSpec& l : c.spec.bypass) layer(l);
  }
  vector(ar, "parameters", c.parameters);
  // Normalization.
  Normalization& n = c.normalization;
  channels(ar, "input_channels", n.input_channels);
  channels(ar, "output_channels", n.output_channels);
  vector(ar, "input_mean", n.input_mean);
  vector(ar, "input_std", n.input_std);
  vector(ar, "output_mean", n.output_mean);
  vector(ar, "output_std", n.output_std);
  // Options.
  enumeration(ar, "trainer", c.trainer);
  TrainOptions& o = c.train_options;
  ar& make_nvp("epochs", o.epochs);
  enumeration(ar, "optimizer", o.optimizer);
  scalar(ar, "lr", o.lr);
  ar& make_nvp("window", o.window);
  ar& make_nvp("warmup", o.warmup);
  ar& make_nvp("batch_windows", o.batch_windows);
  scalar(ar, "clip_norm", o.clip_norm);
  scalar(ar, "val_fraction", o.val_fraction);
  ar& make_nvp("patience", o.patience);
  ar& make_nvp("seed", o.seed);
  ar& make_nvp("threads", o.threads);
  ar& make_nvp("horizon", o.horizon);
  if (version >= 2) {
    ar& make_nvp("anchor_stride", o.anchor_stride);
  } else {
    o.anchor_stride = 0;  // version 1 trained on eval's consecutive windows only
  }
  flag(ar, "initialize", o.initialize);
  scalar(ar, "init_theta_range", o.init.theta_range);
  scalar(ar, "init_b_scale", o.init.b_scale);
  scalar(ar, "init_g", o.init.g);
  if (version >= 3) {
    enumeration(ar, "init_kind", o.init_kind);
    ar& make_nvp("linear_epochs", o.linear_epochs);
    enumeration(ar, "initial_state", o.initial_state);
  }
  if (version >= 4) {
    ar& make_nvp("min_steps", o.min_steps);
    ar& make_nvp("patience_steps", o.patience_steps);
    ar& make_nvp("restarts", o.restarts);
    ar& make_nvp("val_blocks", o.val_blocks);
  }
  if (version >= 5) ar& make_nvp("cv_folds", o.cv_folds);
  if (version >= 6) {
    ar& make_nvp("max_steps", o.max_steps);
    flag(ar, "linear_poles", o.linear_poles);
  }
  if (version >= 7) ints(ar, "random_outputs", o.random_outputs);
  if (version >= 8) scalar(ar, "weight_decay", o.weight_decay);
  scalar(ar, "adam_lr", o.adam.lr);
  scalar(ar, "adam_beta1", o.adam.beta1);
  scalar(ar, "adam_beta2", o.adam.beta2);
  scalar(ar, "adam_epsilon", o.adam.epsilon);
  ar& make_nvp("lbfgs_memory", o.lbfgs.memory);
  scalar(ar, "lbfgs_armijo", o.lbfgs.armijo);
  scalar(ar, "lbfgs_backtrack", o.lbfgs.backtrack);
  ar& make_nvp("lbfgs_max_trials", o.lbfgs.max_trials);
  scalar(ar, "lbfgs_first_step", o.lbfgs.first_step);
  enumeration(ar, "online_variant", c.online_options.variant);
  scalar(ar, "online_eta", c.online_options.eta);
  // Trainer state.
  TrainerState& s = c.state;
  ar& make_nvp("epoch", s.epoch);
  vector(ar, "current_parameters", s.parameters);
  vector(ar, "best_parameters", s.best_parameters);
  scalar(ar, "best_loss", s.best_loss);
  ar& make_nvp("best_epoch", s.best_epoch);
  if (version >= 4) {
    ar& make_nvp("best_start", s.best_start);
    std_doubles(ar, "start_losses", s.start_losses);
  }
  string_field(ar, "random_state", s.random_state);
  vector(ar, "adam_m", s.adam.m);
  vector(ar, "adam_v", s.adam.v);
  ar& make_nvp("adam_t", s.adam.t);
  vectors(ar, "lbfgs_s", s.lbfgs.s);
  vectors(ar, "lbfgs_y", s.lbfgs.y);
  vector(ar, "lbfgs_gradient", s.lbfgs.gradient);
  scalar(ar, "lbfgs_value", s.lbfgs.value);
  flag(ar, "lbfgs_has_value", s.lbfgs.has_value);
  ar& make_nvp("lbfgs_iterations", s.lbfgs.iterations);
  std_doubles(ar, "curve_train", s.curve.train);
  std_doubles(ar, "curve_val", s.curve.val);
  scalar(ar, "seconds", s.seconds);
  // Caller's data.
  string_field(ar, "dataset_settings", c.dataset_settings);
  string_field(ar, "metadata", c.metadata);
}

std::string encode(const Checkpoint& checkpoint, ArchiveFormat format) {
  Checkpoint c = checkpoint;  // transfer() takes a mutable reference for both directions
  std::ostringstream out(std::ios::binary);
  switch (format) {
    case ArchiveFormat::Binary: {
      boost::archive::binary_oarchive ar(out);
      transfer(ar, c);
      break;
    }
    case ArchiveFormat::Text: {
      boost::archive::text_oarchive ar(out);
      transfer(ar, c);
      break;
    }
    case ArchiveFormat::Xml: {
      boost::archive::xml_oarchive ar(out);
      transfer(ar, c);
      break;
    }
  }
  return out.str();
}

// Boost reads its archive signature ("serialization::archive") as a length and the bytes, and
// allocates the length before reading: a damaged length under a rewritten hash made it write a
// 4 GB string (15 s, found by the checkpoint test that damages every byte). The signature is
// checked here first, as the binary and text archives lay it out.
void check_signature(const std::string& payload, ArchiveFormat format) {
  constexpr std::string_view kSignature = "serialization::archive";
  bool ok = true;
  if (format == ArchiveFormat::Binary) {
    std::uint64_t n = 0;
    static_assert(sizeof(std::size_t) == sizeof n, "Boost writes the length as a size_t");
    ok = payload.size() >= sizeof n + kSignature.size();
    if (ok) std::memcpy(&n, payload.data(), sizeof n);
    ok = ok && n == kSignature.size() &&
         std::string_view(payload).substr(sizeof n, kSignature.size()) == kSignature;
  } else if (format == ArchiveFormat::Text) {
    ok = std::string_view(payload).starts_with(std::to_string(kSignature.size()) + " " +
                                               std::string(kSignature));
  }
  if (!ok) throw Error("the payload does not start with a Boost archive signature");
}

Checkpoint decode(const std::string& payload, ArchiveFormat format, int version) {
  check_signature(payload, format);
  Checkpoint c;
  g_payload_bytes = static_cast<std::int64_t>(payload.size());
  std::istringstream in(payload, std::ios::binary);
  switch (format) {
    case ArchiveFormat::Binary: {
      boost::archive::binary_iarchive ar(in);
      transfer(ar, c, version);
      break;
    }
    case ArchiveFormat::Text: {
      boost::archive::text_iarchive ar(in);
      g_text_stream = &in;
      transfer(ar, c, version);
      break;
    }
    case ArchiveFormat::Xml: {
      boost::archive::xml_iarchive ar(in);
      transfer(ar, c, version);
      break;
    }
  }
  return c;
}

constexpr std::string_view kMagic = "anemone-checkpoint";

}  // namespace

std::string checkpoint_to_bytes(const Checkpoint& checkpoint, ArchiveFormat format) {
  std::string payload;
  try {
    payload = encode(checkpoint, format);
  } catch (const std::exception& e) {
    throw Error(std::string("cannot encode checkpoint: ") + e.what());
  }
  return std::string(kMagic) + " " + std::to_string(kCheckpointFormatVersion) + " " +
         std::string(to_string(format)) + " " + std::to_string(payload.size()) + " " +
         logger::sha256_hex(payload) + "\n" + payload;
}

void save_checkpoint(const std::filesystem::path& path, const Checkpoint& checkpoint,
                     ArchiveFormat format) {
  std::string bytes;
  try {
    bytes = checkpoint_to_bytes(checkpoint, format);
  } catch (const Error& e) {
    throw Error(path.string() + ": " + e.what());
  }
  schema::replace_file(path, bytes);
}

Checkpoint load_checkpoint(const std::filesystem::path& path) {
  if (std::filesystem::is_directory(path))
    throw Error(path.string() + " is a folder, not a checkpoint");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open checkpoint " + path.string() + ": " + std::strerror(errno));
  std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return checkpoint_from_bytes(content, path.string());
}

Checkpoint checkpoint_from_bytes(const std::string& content, const std::string& name) {
  const std::size_t eol = content.find('\n');
  const std::string header = content.substr(0, std::min<std::size_t>(eol, 200));
  if (eol == std::string::npos || header.rfind(std::string(kMagic) + " ", 0) != 0) {
    throw Error(name + " is not an anemone checkpoint (its first line does not start with '" +
                std::string(kMagic) + "')");
  }
  std::istringstream h(header);
  std::string magic, version_text, format_text, size_text, hash;
  h >> magic >> version_text >> format_text >> size_text >> hash;
  const auto version = parse_int(version_text);
  if (!version)
    throw Error(name + ": malformed checkpoint header (format version '" + version_text + "')");
  if (*version < kOldestCheckpointFormatVersion || *version > kCheckpointFormatVersion) {
    throw Error(name + " has checkpoint format version " + version_text +
                "; this anemone reads versions " + std::to_string(kOldestCheckpointFormatVersion) +
                " to " + std::to_string(kCheckpointFormatVersion));
  }
  ArchiveFormat format;
  try {
    format = parse_archive_format(format_text);
  } catch (const Error&) {
    throw Error(name + ": malformed checkpoint header (archive '" + format_text + "')");
  }
  const auto size = parse_int(size_text);
  if (!size || *size < 0 || hash.size() != 64)
    throw Error(name + ": malformed checkpoint header (payload size or checksum)");
  const std::string payload = content.substr(eol + 1);
  if (static_cast<std::int64_t>(payload.size()) != *size) {
    throw Error(name + " is truncated or damaged: the header announces " + size_text +
                " payload bytes, the file holds " + std::to_string(payload.size()));
  }
  if (logger::sha256_hex(payload) != hash)
    throw Error(name + " is corrupted: the payload's SHA-256 does not match the header");
  Checkpoint c;
  try {
    c = decode(payload, format, static_cast<int>(*version));
  } catch (const Error& e) {
    throw Error(name + ": cannot decode the checkpoint: " + e.what());
  } catch (const std::exception& e) {
    throw Error(name + ": cannot decode the checkpoint: " + e.what());
  }
  try {
    c.spec.validate();
    // From the spec alone: a damaged size (a layer of millions of neurons under a rewritten hash)
    // is refused before anything would allocate it.
    const Index needed = c.spec.parameter_count();
    if (c.parameters.size() != needed) {
      throw Error("it holds " + std::to_string(c.parameters.size()) +
                  " parameters, the architecture needs " + std::to_string(needed));
    }
    if (c.state.started() && c.state.parameters.size() != needed)
      throw Error("its training state does not fit the architecture");
  } catch (const Error& e) {
    throw Error(name + " is inconsistent: " + e.what());
  }
  return c;
}

}  // namespace anemone::analysis
