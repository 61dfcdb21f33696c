// Keeps the test-support library non-empty whatever helpers it holds.
namespace tiltopt::testing {
int test_support_anchor = 0;
}  // namespace tiltopt::testing
