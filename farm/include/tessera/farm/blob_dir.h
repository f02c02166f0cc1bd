// The content-addressed blob directory shared by the coordinator (uploads) and the worker
// (its cache): blobs as files named by their SHA-256 under one folder.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "tessera/digest.h"

namespace tessera::farm {

// Blobs as files named by their SHA-256 under one folder; a file is written to a temporary
// name and renamed once its bytes were checked, so a present file is always complete.
class BlobDir {
public:
    explicit BlobDir(std::filesystem::path dir);
    const std::filesystem::path& dir() const { return dir_; }
    std::filesystem::path pathOf(const Digest& d) const;
    // True when the blob is present with the right size (its hash was checked on entry).
    bool has(const Digest& d) const;
    // Stores `data` if it matches `d`; throws tessera::Error otherwise.
    void put(const Digest& d, const std::string& data);
    std::string read(const Digest& d) const;
    // Total bytes of the blobs present.
    uint64_t totalBytes() const;
    // Deletes the temporary files of writes that never finished (a process killed mid-upload
    // or mid-fetch); call at start, when no writer of this folder runs. Returns their number.
    size_t removeTemporaries();

    // Writes one blob that arrives in chunks.
    class Writer {
    public:
        Writer(BlobDir& dir, Digest d);
        ~Writer();
        void append(const std::string& chunk);
        uint64_t received() const { return received_; }
        bool complete() const { return received_ == digest_.size; }
        // Checks the hash and renames into place; throws on a mismatch.
        void commit();

    private:
        BlobDir& dir_;
        Digest digest_;
        std::filesystem::path tmp_;
        std::FILE* f_ = nullptr;
        Sha256 hash_;
        uint64_t received_ = 0;
        bool done_ = false;
    };

private:
    std::filesystem::path dir_;
};

}  // namespace tessera::farm
