//! Independent numeric references for the test suite.
