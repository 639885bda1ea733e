//! What a failed study step reports: the text to show and the exit status
//! the `hilc` command gives for it.

/// A failure: what to print and the exit status.
#[derive(Debug)]
pub struct Failure {
    /// The rendered message (diagnostics included); empty when everything
    /// was said already.
    pub message: String,
    pub status: u8,
}

impl Failure {
    /// A usage or I/O problem outside the model (exit 2).
    pub fn usage(message: impl Into<String>) -> Failure {
        Failure {
            message: message.into(),
            status: 2,
        }
    }
    /// A mistake in the model, its scenario or a file it names (exit 1).
    pub fn model(message: impl Into<String>) -> Failure {
        Failure {
            message: message.into(),
            status: 1,
        }
    }
}
