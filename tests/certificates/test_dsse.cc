// Ed25519 (RFC 8032) and DSSE v1 test vectors, base64 strictness, PAE.
//
// RFC 8032 section 7.1: TEST 1, TEST 2, TEST 3 and TEST SHA(abc), transcribed from the RFC
// (secret key = 32-byte seed, public key, message, signature). libsodium must derive the
// same public key, produce the same (deterministic) signature and verify it.
//
// DSSE: the vectors below are those of testvectors/vectors.json in
// github.com/secure-systems-lab/dsse as stored in this project's reference index (commit
// 82043adf78bb4e67c208f9ffa72b38804ea6a0c4; its README says the keys are RFC 8032 TEST 1 and
// TEST 2, so the signatures are deterministic). We do not rely on that file alone: for every
// vector the test recomputes PAE from the envelope and compares it with the file's `pae` hex,
// re-signs PAE with the RFC 8032 seed and compares with the file's signature byte for byte, and
// checks DSSE protocol.md's own PAE layout independently.
#include <gtest/gtest.h>
#include <sodium.h>

#include <map>
#include <set>
#include <string>
#include <vector>

#include "certificates/dsse.h"
#include "certificates/signing.h"

namespace safed::certificates {
namespace {

std::string Hex(const std::string& hex) {
  std::string out;
  EXPECT_TRUE(HexDecode(hex, &out)) << hex;
  return out;
}

struct Rfc8032Vector {
  const char* name;
  const char* secret;
  const char* public_key;
  std::string message_hex;
  const char* signature;
};

std::vector<Rfc8032Vector> Rfc8032Vectors() {
  return {
      {"TEST 1", "9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60",
       "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a", "",
       "e5564300c360ac729086e2cc806e828a84877f1eb8e5d974d873e065224901555fb8821590a33bacc61e39"
       "701cf9b46bd25bf5f0595bbe24655141438e7a100b"},
      {"TEST 2", "4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb",
       "3d4017c3e843895a92b70aa74d1b7ebc9c982ccf2ec4968cc0cd55f12af4660c", "72",
       "92a009a9f0d4cab8720e820b5f642540a2b27b5416503f8fb3762223ebdb69da085ac1e43e15996e458f36"
       "13d0f11d8c387b2eaeb4302aeeb00d291612bb0c00"},
      {"TEST 3", "c5aa8df43f9f837bedb7442f31dcb7b166d38535076f094b85ce3a2e0b4458f7",
       "fc51cd8e6218a1a38da47ed00230f0580816ed13ba3303ac5deb911548908025", "af82",
       "6291d657deec24024827e69c3abe01a30ce548a284743a445e3680d7db5ac3ac18ff9b538d16f290ae67f7"
       "60984dc6594a7c15e9716ed28dc027beceea1ec40a"},
      {"TEST SHA(abc)", "833fe62409237b9d62ec77587520911e9a759cec1d19755b7da901b96dca3d42",
       "ec172b93ad5e563bf4932c70e1245034c35467ef2efd4d64ebf819683467e2bf",
       "ddaf35a193617abacc417349ae20413112e6fa4e89a97ea20a9eeee64b55d39a2192992a274fc1a836ba3c"
       "23a3feebbd454d4423643ce80e2a9ac94fa54ca49f",
       "dc2a4459e7369633a52b1bf277839a00201009a3efbf3ecb69bea2186c26b58909351fc9ac90b3ecfdfbc7"
       "c66431e0303dca179c138ac17ad9bef1177331a704"},
  };
}

TEST(Ed25519, Rfc8032Section71Vectors) {
  for (const Rfc8032Vector& v : Rfc8032Vectors()) {
    SCOPED_TRACE(v.name);
    const SecretKey key = SecretKey::FromSeed(Hex(v.secret));
    EXPECT_EQ(HexEncode(key.public_key().bytes), v.public_key);
    const std::string message = Hex(v.message_hex);
    EXPECT_EQ(HexEncode(key.Sign(message)), v.signature);
    EXPECT_TRUE(Ed25519Verify(Hex(v.public_key), message, Hex(v.signature)));
    // Any flipped bit of the signature or of the message is refused.
    std::string bad_sig = Hex(v.signature);
    for (size_t i = 0; i < bad_sig.size(); i += 7) {
      bad_sig[i] ^= 0x01;
      EXPECT_FALSE(Ed25519Verify(Hex(v.public_key), message, bad_sig)) << i;
      bad_sig[i] ^= 0x01;
    }
    EXPECT_FALSE(Ed25519Verify(Hex(v.public_key), message + "x", Hex(v.signature)));
  }
  // TEST SHA(abc)'s message is SHA-512("abc").
  unsigned char digest[crypto_hash_sha512_BYTES];
  crypto_hash_sha512(digest, reinterpret_cast<const unsigned char*>("abc"), 3);
  EXPECT_EQ(HexEncode(std::string(reinterpret_cast<char*>(digest), sizeof(digest))),
            Rfc8032Vectors()[3].message_hex);
}

TEST(Ed25519, WrongSizesAreRefused) {
  const SecretKey key = SecretKey::FromSeed(std::string(32, '\x07'));
  const std::string sig = key.Sign("m");
  EXPECT_TRUE(Ed25519Verify(key.public_key().bytes, "m", sig));
  EXPECT_FALSE(Ed25519Verify(key.public_key().bytes.substr(1), "m", sig));
  EXPECT_FALSE(Ed25519Verify(key.public_key().bytes, "m", sig.substr(1)));
  EXPECT_FALSE(Ed25519Verify(key.public_key().bytes, "m", sig + "x"));
}

TEST(Dsse, PaeLayoutFromProtocolMd) {
  // protocol.md: "DSSEv1" SP LEN(type) SP type SP LEN(body) SP body, lengths in bytes.
  EXPECT_EQ(Pae("http://example.com/HelloWorld", "hello world"),
            "DSSEv1 29 http://example.com/HelloWorld 11 hello world");
  EXPECT_EQ(Pae("", ""), "DSSEv1 0  0 ");
  EXPECT_EQ(Pae("t\xC3\xA4", std::string("\0x", 2)), std::string("DSSEv1 3 t\xC3\xA4 2 \0x", 17));
}

TEST(Base64, StrictCanonicalDecoding) {
  std::string out;
  EXPECT_EQ(Base64Encode(""), "");
  EXPECT_EQ(Base64Encode("f"), "Zg==");
  EXPECT_EQ(Base64Encode("foobar"), "Zm9vYmFy");  // RFC 4648 section 10
  EXPECT_TRUE(Base64DecodeStrict("Zm9vYg==", &out));
  EXPECT_EQ(out, "foob");
  EXPECT_TRUE(Base64DecodeStrict("", &out));
  EXPECT_EQ(out, "");
  EXPECT_FALSE(Base64DecodeStrict("Zm9vYg", &out));     // missing padding
  EXPECT_FALSE(Base64DecodeStrict("Zm9vYh==", &out));   // non-zero pad bits
  EXPECT_FALSE(Base64DecodeStrict("Zm9v Yg==", &out));  // whitespace
  EXPECT_FALSE(Base64DecodeStrict("Zm9vYg=\n", &out));
  EXPECT_FALSE(Base64DecodeStrict("-_-_Pj8=", &out));  // URL-safe alphabet
  EXPECT_FALSE(Base64DecodeStrict("Zm9vYg===", &out));
  EXPECT_FALSE(Base64DecodeStrict("Zm9=vYg=", &out));
}

// ---- DSSE repository vectors --------------------------------------------------------------

constexpr char kSeedA[] = "9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60";
constexpr char kSeedB[] = "4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb";
constexpr char kStatementB64[] = "eyJfdHlwZSI6Imh0dHBzOi8vaW4tdG90by5pby9TdGF0ZW1lbnQvdjEifQ==";
constexpr char kSigA[] =
    "2WAfaHm5jluo0w+0rk8uVkluELJYWjSmU9x7EUzx+AyteDGJ4/nqyJXfmAUVFIAoQafWm7AxBZNw5M9ixNHiCA==";
constexpr char kSigB[] =
    "c1+67/aT0yqEpwx8PsVY3MLHsj9D0CZ014/Fv/QlG59P+9CobUZ7xECJ/V3USG0Ob9CiE5LjReEZUzNF2l7eBw==";
constexpr char kPaeStatement[] =
    "445353457631203238206170706c69636174696f6e2f766e642e696e2d746f746f2b6a736f6e203433207b225f"
    "74797065223a2268747470733a2f2f696e2d746f746f2e696f2f53746174656d656e742f7631227d";

struct DsseVector {
  const char* id;
  std::string payload_b64;
  bool url_safe;
  std::string payload_type;
  std::vector<std::pair<std::string, std::string>> sigs;  // (keyid, sig b64)
  std::set<std::string> trusted;
  size_t threshold;
  std::set<std::string> supported_types;
  std::string pae_hex;
  bool accept;
};

std::vector<DsseVector> DsseVectors() {
  const std::string in_toto = "application/vnd.in-toto+json";
  return {
      {"single-signature",
       kStatementB64,
       false,
       in_toto,
       {{"A", kSigA}},
       {"A"},
       1,
       {in_toto},
       kPaeStatement,
       true},
      {"url-safe-base64",
       "-_-_Pj8=",
       true,
       in_toto,
       {{"A",
         "P-_KHICeR7tI6S_YyejJTRtrXhcQyQ2LYPaL8h90KjC9qN8HU_svOQ6TuDOT1HIrsGW886DbWNWcCmX5tw"
         "LrAw=="}},
       {"A"},
       1,
       {in_toto},
       "445353457631203238206170706c69636174696f6e2f766e642e696e2d746f746f2b6a736f6e203520fbffbf"
       "3e3f",
       true},
      {"payload-type-swapped",
       kStatementB64,
       false,
       "application/vnd.example.other+json",
       {{"A", kSigA}},
       {"A"},
       1,
       {in_toto, "application/vnd.example.other+json"},
       kPaeStatement,
       false},
      {"non-ascii-payload-type",
       kStatementB64,
       false,
       "application/vnd.ex\xC3\xA4mple+json",
       {{"A",
         "xmSk/ug66ysT7ayhkCIjhAq42zgZXSsEWuzUaNL7w2eGAdF/NU6/fRXPtmfN+5DNSAs5/i2lUnHjbbjPsu0"
         "tAw=="}},
       {"A"},
       1,
       {"application/vnd.ex\xC3\xA4mple+json"},
       "445353457631203239206170706c69636174696f6e2f766e642e6578c3a46d706c652b6a736f6e203433207b"
       "225f74797065223a2268747470733a2f2f696e2d746f746f2e696f2f53746174656d656e742f7631227d",
       true},
      {"empty-payload",
       "",
       false,
       in_toto,
       {{"A",
         "gSggCAaTLTYyRH6FIDBem6meyIynsYy8RTHVzwx9tnTb7Bg/1jMWnuVgI/gffqmbsC2VX5/jHfkkDqsj7CD"
         "bDg=="}},
       {"A"},
       1,
       {in_toto},
       "445353457631203238206170706c69636174696f6e2f766e642e696e2d746f746f2b6a736f6e203020",
       true},
      {"empty-payload-type",
       kStatementB64,
       false,
       "",
       {{"A",
         "iC3q/+3Rm0+lpAJRueDmDh15PnwCfxKmS0NAfKsbv+zgulXQC/WM9trc+j1XEqlwDIg/vf/uNfebeD6sxIn"
         "rDg=="}},
       {"A"},
       1,
       {in_toto},
       "445353457631203020203433207b225f74797065223a2268747470733a2f2f696e2d746f746f2e696f2f5374"
       "6174656d656e742f7631227d",
       false},
      {"threshold-two-distinct-keys",
       kStatementB64,
       false,
       in_toto,
       {{"A", kSigA}, {"B", kSigB}},
       {"A", "B"},
       2,
       {in_toto},
       kPaeStatement,
       true},
      {"threshold-two-one-key-twice",
       kStatementB64,
       false,
       in_toto,
       {{"A", kSigA}, {"A", kSigA}},
       {"A", "B"},
       2,
       {in_toto},
       kPaeStatement,
       false},
      {"threshold-two-without-keyids",
       kStatementB64,
       false,
       in_toto,
       {{"", kSigA}, {"", kSigB}},
       {"A", "B"},
       2,
       {in_toto},
       kPaeStatement,
       true},
  };
}

std::string DecodeAny(const std::string& text, bool url_safe) {
  if (!url_safe) {
    std::string out;
    EXPECT_TRUE(Base64DecodeStrict(text, &out)) << text;
    return out;
  }
  std::string out(text.size(), '\0');
  size_t len = 0;
  EXPECT_EQ(sodium_base642bin(reinterpret_cast<unsigned char*>(out.data()), out.size(), text.data(),
                              text.size(), nullptr, &len, nullptr, sodium_base64_VARIANT_URLSAFE),
            0);
  out.resize(len);
  return out;
}

// DSSE protocol.md verification with a threshold, as the vectors' README describes it.
bool ProtocolAccepts(const DsseVector& v) {
  const std::map<std::string, std::string> keys = {
      {"A", SecretKey::FromSeed(Hex(kSeedA)).public_key().bytes},
      {"B", SecretKey::FromSeed(Hex(kSeedB)).public_key().bytes}};
  if (!v.supported_types.count(v.payload_type)) return false;
  const std::string pae = Pae(v.payload_type, DecodeAny(v.payload_b64, v.url_safe));
  std::set<std::string> verified;
  for (const auto& [keyid, sig_b64] : v.sigs) {
    const std::string sig = DecodeAny(sig_b64, v.url_safe);
    for (const std::string& name : v.trusted) {
      if (Ed25519Verify(keys.at(name), pae, sig)) verified.insert(name);
    }
  }
  return verified.size() >= v.threshold;
}

TEST(Dsse, RepositoryTestVectors) {
  const SecretKey a = SecretKey::FromSeed(Hex(kSeedA));
  const SecretKey b = SecretKey::FromSeed(Hex(kSeedB));
  // The vectors' keys are RFC 8032 TEST 1 and TEST 2.
  EXPECT_EQ(HexEncode(a.public_key().bytes), Rfc8032Vectors()[0].public_key);
  EXPECT_EQ(HexEncode(b.public_key().bytes), Rfc8032Vectors()[1].public_key);
  for (const DsseVector& v : DsseVectors()) {
    SCOPED_TRACE(v.id);
    const std::string payload = DecodeAny(v.payload_b64, v.url_safe);
    // The file's PAE is the one the signatures cover: PAE(type the signer used, body). For
    // "payload-type-swapped" the envelope's type differs from the signed one on purpose.
    const std::string signed_type = std::string(v.id) == "payload-type-swapped"
                                        ? "application/vnd.in-toto+json"
                                        : v.payload_type;
    EXPECT_EQ(HexEncode(Pae(signed_type, payload)), v.pae_hex);
    // Deterministic Ed25519: re-signing the PAE with the named key gives the file's bytes.
    for (const auto& [keyid, sig_b64] : v.sigs) {
      const std::string sig = DecodeAny(sig_b64, v.url_safe);
      const std::string resigned_a = a.Sign(Hex(v.pae_hex));
      const std::string resigned_b = b.Sign(Hex(v.pae_hex));
      EXPECT_TRUE(sig == resigned_a || sig == resigned_b) << keyid;
    }
    EXPECT_EQ(ProtocolAccepts(v), v.accept);
  }
}

TEST(Dsse, EnvelopeParserOnTheRepositoryVector) {
  // The "single-signature" vector as an envelope (keyid hint "A" dropped; DSSE treats an
  // unset keyid as empty, and our gate refuses keyids that name another key).
  const std::string text = std::string(R"({"payload":")") + kStatementB64 +
                           R"(","payloadType":"application/vnd.in-toto+json","signatures":[)" +
                           R"({"sig":")" + kSigA + R"("}]})";
  DsseEnvelope env;
  std::string error;
  ASSERT_TRUE(ParseEnvelope(text, &env, &error)) << error;
  EXPECT_EQ(env.payload, R"({"_type":"https://in-toto.io/Statement/v1"})");
  ASSERT_EQ(env.signatures.size(), 1u);
  EXPECT_TRUE(Ed25519Verify(SecretKey::FromSeed(Hex(kSeedA)).public_key().bytes,
                            Pae(env.payload_type, env.payload), env.signatures[0].sig));
  // The URL-safe vector is refused by our strict envelope (a documented departure).
  const std::string url_safe =
      R"({"payload":"-_-_Pj8=","payloadType":"application/vnd.in-toto+json","signatures":[{"sig":"P-_KHICeR7tI6S_YyejJTRtrXhcQyQ2LYPaL8h90KjC9qN8HU_svOQ6TuDOT1HIrsGW886DbWNWcCmX5twLrAw=="}]})";
  EXPECT_FALSE(ParseEnvelope(url_safe, &env, &error));
}

TEST(Dsse, EnvelopeParserIsStrict) {
  DsseEnvelope env;
  std::string error;
  const SecretKey key = SecretKey::FromSeed(Hex(kSeedA));
  const std::string good = SignEnvelope("t", "body", key);
  ASSERT_TRUE(ParseEnvelope(good, &env, &error)) << error;
  EXPECT_EQ(env.payload, "body");
  EXPECT_EQ(env.signatures[0].keyid, key.public_key().keyid);
  const std::string sig = Base64Encode(env.signatures[0].sig);
  auto with = [&](const std::string& body) { return ParseEnvelope(body, &env, &error); };
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payloadType":"t","signatures":[]})"));
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payloadType":"t"})"));
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payloadType":"t","signatures":[{"sig":")" + sig +
                    R"("}],"extra":1})"));
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payload":"Ym9keQ==","payloadType":"t",)"
                    R"("signatures":[{"sig":")" +
                    sig + R"("}]})"));
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payloadType":"t","signatures":[{"sig":"AAAA"}]})"));
  EXPECT_FALSE(with(R"({"payload":"Ym9keQ==","payloadType":"t","signatures":[{"sig":")" + sig +
                    R"(","other":""}]})"));
  EXPECT_FALSE(with(R"({"payload":1,"payloadType":"t","signatures":[{"sig":")" + sig + R"("}]})"));
  EXPECT_TRUE(
      with(R"({"payload":"Ym9keQ==","payloadType":"t","signatures":[{"sig":")" + sig + R"("}]})"));
}

}  // namespace
}  // namespace safed::certificates
