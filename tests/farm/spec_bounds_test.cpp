// A job spec costs the coordinator only what it uses: its repeated fields hold what a job can
// use, the whole spec is bounded, and fields this coordinator does not know are not kept.
// Over raw gRPC, as a hostile client would send them.
#include <google/protobuf/unknown_field_set.h>
#include <gtest/gtest.h>

#include "hostile_fixture.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

// `m` with an unknown length-delimited field (number 1000) of `bytes` appended, as a newer or
// hostile client would send it.
template <class M>
M withUnknownField(const M& m, size_t bytes) {
    std::string wire = m.SerializeAsString();
    auto varint = [&wire](uint64_t v) {
        while (v >= 0x80) {
            wire.push_back(char(v | 0x80));
            v >>= 7;
        }
        wire.push_back(char(v));
    };
    varint((1000u << 3) | 2);
    varint(bytes);
    wire.append(bytes, 'u');
    M out;
    EXPECT_TRUE(out.ParseFromString(wire));
    return out;
}

bool hasUnknownFields(const google::protobuf::Message& m) {
    const google::protobuf::Reflection* r = m.GetReflection();
    if (!r->GetUnknownFields(m).empty()) return true;
    std::vector<const google::protobuf::FieldDescriptor*> fields;
    r->ListFields(m, &fields);
    for (const auto* f : fields) {
        if (f->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) continue;
        if (f->is_repeated()) {
            for (int i = 0; i < r->FieldSize(m, f); ++i)
                if (hasUnknownFields(r->GetRepeatedMessage(m, f, i))) return true;
        } else if (hasUnknownFields(r->GetMessage(m, f))) {
            return true;
        }
    }
    return false;
}

}  // namespace

// The EXR header's matrices are 4x4: 16 floats or none.
TEST_F(HostileTest, CameraMatricesHoldSixteenFloatsOrNone) {
    start();
    for (int which = 0; which < 2; ++which)
        for (int n : {1, 15, 17, 1000}) {
            v1::JobSpec s = spec();
            for (int i = 0; i < n; ++i) {
                s.add_world_to_camera(which == 0 ? 1.0f : 0.0f);
                s.add_world_to_ndc(which == 1 ? 1.0f : 0.0f);
            }
            // The other matrix is a valid 4x4.
            auto* other = which == 0 ? s.mutable_world_to_ndc() : s.mutable_world_to_camera();
            other->Resize(16, 0.0f);
            grpc::Status st = submit(s, nullptr);
            EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << which << " " << n;
            const char* name = which == 0 ? "world_to_camera" : "world_to_ndc";
            EXPECT_NE(st.error_message().find(name), std::string::npos) << st.error_message();
            EXPECT_NE(st.error_message().find("16"), std::string::npos) << st.error_message();
        }
    v1::JobSpec s = spec();
    s.mutable_world_to_camera()->Resize(16, 0.5f);
    s.mutable_world_to_ndc()->Resize(16, 0.25f);
    submitOk(s);
    submitOk(spec());  // none
}

// A spec padded far beyond what a job needs is refused, naming the bound, whatever pads it.
TEST_F(HostileTest, APaddedSpecIsRefusedNamingTheBound) {
    start();
    const size_t pad = size_t(12) << 20;
    v1::JobSpec floats = spec();
    floats.mutable_world_to_ndc()->Resize(int(pad / 4), 1.0f);
    v1::JobSpec unknown = withUnknownField(spec(), pad);
    v1::JobSpec nested = spec();
    *nested.mutable_manifest() = withUnknownField(nested.manifest(), pad);
    for (const v1::JobSpec* s : {&floats, &unknown, &nested}) {
        ASSERT_GT(s->ByteSizeLong(), pad);
        grpc::Status st = submit(*s, nullptr);
        EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_NE(st.error_message().find("--max-spec-bytes"), std::string::npos)
            << st.error_message();
    }
    // The bound is a flag.
    stop();
    opts_.limits.maxSpecBytes = 1024;
    start();
    v1::JobSpec named = spec();
    named.set_name(std::string(200, 'n'));
    named.mutable_world_to_camera()->Resize(16, 1.0f);
    named.mutable_world_to_ndc()->Resize(16, 1.0f);
    submitOk(named);
    grpc::Status st = submit(withUnknownField(spec(), 2048), nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("1024"), std::string::npos) << st.error_message();
}

// Fields this coordinator does not know (in the spec or the messages inside it) are dropped
// before the spec is kept: they are neither stored nor in memory.
TEST_F(HostileTest, UnknownFieldsOfASpecAreNotKept) {
    start();
    v1::JobSpec s = withUnknownField(spec(), 4096);
    *s.mutable_manifest() = withUnknownField(s.manifest(), 4096);
    *s.mutable_manifest()->mutable_scene()->mutable_digest() =
        withUnknownField(s.manifest().scene().digest(), 4096);
    ASSERT_TRUE(hasUnknownFields(s));
    const std::string id = submitOk(s);
    stop();
    bool found = false;
    for (const JobRecord& r : SqliteStateStore(dir_ / "tessera.db").loadJobs()) {
        if (r.id != id) continue;
        found = true;
        EXPECT_FALSE(hasUnknownFields(r.spec));
        EXPECT_LT(r.spec.ByteSizeLong(), 4096u);
    }
    EXPECT_TRUE(found);
}
