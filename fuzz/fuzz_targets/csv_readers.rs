//! Fuzz target `csv_readers`: a thin wrapper around `hwirl_tests::targets::csv_readers` (see there),
//! under an allocator that aborts on any allocation above the readers' budget.
#![no_main]

#[global_allocator]
static BUDGET: hwirl_tests::targets::BudgetAllocator = hwirl_tests::targets::BudgetAllocator;

libfuzzer_sys::fuzz_target!(|data: &[u8]| hwirl_tests::targets::csv_readers(data));
