// SHA-256 (logger/hash.hpp) against the known answers of FIPS 180-2, appendix B, and the
// empty message; pieces, bytes and files hash as the whole text does.
#include "anemone/logger/hash.hpp"

#include <catch2/catch.hpp>
#include <cstddef>
#include <span>
#include <string>

#include "anemone/schema/error.hpp"
#include "support.hpp"

namespace al = anemone::logger;

TEST_CASE("SHA-256 gives the FIPS 180-2 known answers", "[logger][hash]") {
  CHECK(al::sha256_hex("abc") ==
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(al::sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  CHECK(al::sha256_hex(two_blocks) ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  // One million 'a', fed in uneven pieces.
  al::Sha256 million;
  const std::string piece(999, 'a');
  std::size_t fed = 0;
  while (fed + piece.size() <= 1'000'000) {
    million.update(piece);
    fed += piece.size();
  }
  million.update(std::string(1'000'000 - fed, 'a'));
  CHECK(million.hex() == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("SHA-256 of pieces, of bytes and of a file equals that of the whole text",
          "[logger][hash]") {
  const std::string text = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  al::Sha256 pieces;
  pieces.update(text.substr(0, 5)).update(text.substr(5, 50)).update(text.substr(55));
  CHECK(pieces.hex() == al::sha256_hex(text));
  al::Sha256 bytes;
  bytes.update(std::as_bytes(std::span(text.data(), text.size())));
  CHECK(bytes.hex() == al::sha256_hex(text));
  anemone::test::TempDir dir;
  anemone::test::write_file(dir / "t.txt", text);
  CHECK(al::sha256_file(dir / "t.txt") == al::sha256_hex(text));
  CHECK_THROWS_AS(al::sha256_file(dir / "missing.txt"), anemone::Error);
}
