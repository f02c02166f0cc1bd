#include "tessera/digest.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <type_traits>
#include <utility>
#include <vector>

#include "tessera/error.h"
#include "tessera/farm/blob_dir.h"
#include "tessera/farm/common.h"

using namespace tessera;

TEST(Digest, KnownVectors) {
    // FIPS 180-2 test vectors.
    EXPECT_EQ(digestOf("abc").sha256,
              "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(digestOf("").sha256,
              "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(digestOf("abc").size, 3u);
    EXPECT_TRUE(isValidSha256Hex(digestOf("x").sha256));
    EXPECT_FALSE(isValidSha256Hex("../etc/passwd"));
    EXPECT_FALSE(isValidSha256Hex(std::string(64, 'A')));
}

TEST(Digest, IncrementalEqualsWhole) {
    std::string data(200000, '\0');
    for (size_t i = 0; i < data.size(); ++i) data[i] = char(i * 31 + 7);
    Sha256 h;
    for (size_t i = 0; i < data.size(); i += 4097) h.update(std::string_view(data).substr(i, 4097));
    EXPECT_EQ(h.finishHex(), digestOf(data).sha256);
}

TEST(BlobDir, StoresOnlyMatchingData) {
    auto dir = std::filesystem::path("blobdir-test");
    std::filesystem::remove_all(dir);
    farm::BlobDir b(dir);
    Digest d = digestOf("hello");
    EXPECT_FALSE(b.has(d));
    b.put(d, "hello");
    EXPECT_TRUE(b.has(d));
    EXPECT_EQ(b.read(d), "hello");
    // Same hash, wrong size: a different blob.
    EXPECT_FALSE(b.has(Digest{d.sha256, 6}));
    Digest other = digestOf("world");
    EXPECT_THROW(b.put(other, "worle"), Error);   // bytes do not match the hash
    EXPECT_THROW(b.put(other, "worlds"), Error);  // longer than the digest says
    EXPECT_THROW(b.put(other, "worl"), Error);    // shorter
    EXPECT_FALSE(b.has(other));
    // Nothing half-written is left behind.
    size_t files = 0;
    for (auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++files;
    EXPECT_EQ(files, 1u);
    EXPECT_THROW(b.pathOf(Digest{"../x", 1}), Error);
}

size_t filesIn(const std::filesystem::path& dir) {
    size_t n = 0;
    for (auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++n;
    return n;
}

TEST(BlobDir, WriterIsMoveOnlyAndOwnsItsFile) {
    static_assert(!std::is_copy_constructible_v<farm::BlobDir::Writer>);
    static_assert(!std::is_copy_assignable_v<farm::BlobDir::Writer>);
    static_assert(std::is_nothrow_move_constructible_v<farm::BlobDir::Writer>);
    auto dir = std::filesystem::path("blobdir-writer-test");
    std::filesystem::remove_all(dir);
    farm::BlobDir b(dir);
    Digest d = digestOf("hello world");
    {
        farm::BlobDir::Writer w(b, d);
        w.append("hello ");
        farm::BlobDir::Writer moved(std::move(w));  // the moved-from one must not close or remove
        moved.append("world");
        moved.commit();
    }
    EXPECT_EQ(b.read(d), "hello world");
    EXPECT_EQ(filesIn(dir), 1u);
    {
        // Assigning over a writer in progress discards its temporary file.
        farm::BlobDir::Writer a(b, digestOf("a"));
        a.append("a");
        a = farm::BlobDir::Writer(b, digestOf("b"));
        EXPECT_EQ(filesIn(dir), 2u);  // the blob and b's temporary file
    }
    EXPECT_EQ(filesIn(dir), 1u);  // an uncommitted writer leaves nothing behind
}

TEST(FarmCommon, ManifestPaths) {
    EXPECT_EQ(farm::manifestPathProblem("scene.xml"), "");
    EXPECT_EQ(farm::manifestPathProblem("meshes/a b.obj"), "");
    const std::vector<std::string> bad = {"",
                                          "/etc/passwd",
                                          "../x",
                                          "a/../../x",
                                          "a/./b",
                                          "./a",
                                          "a//b",
                                          "a/",
                                          "a\\b",
                                          "..",
                                          ".",
                                          "a\nb",
                                          std::string(256, 'x'),
                                          std::string(1025, 'x'),
                                          std::string("a\0b", 3)};
    for (const std::string& p : bad) EXPECT_NE(farm::manifestPathProblem(p), "") << p;
}
