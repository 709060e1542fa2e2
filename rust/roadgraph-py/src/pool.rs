//! Fork safety for rayon: every binding that runs rayon work goes through [`in_pool`].

/// The process that loaded the module ([`init`] is called from the module initialiser).
static MAIN_PID: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
static CHILD_POOL: std::sync::OnceLock<(u32, Option<rayon::ThreadPool>)> = std::sync::OnceLock::new();

/// Run `f` (which uses rayon) safely after `fork()`: rayon's global pool does not survive a
/// fork (its threads stay in the parent; a forked child -- a torch DataLoader worker --
/// would wait for them forever). In a process other than the one that loaded the module,
/// `f` runs in a pool of that process's own.
pub(crate) fn in_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let pid = std::process::id();
    if *MAIN_PID.get_or_init(|| pid) == pid {
        return f();
    }
    let (owner, pool) = CHILD_POOL.get_or_init(|| (pid, rayon::ThreadPoolBuilder::new().build().ok()));
    match pool {
        Some(pool) if *owner == pid => pool.install(f),
        _ => match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
            Ok(pool) => pool.install(f),
            Err(_) => f(),
        },
    }
}

/// Record the loading process; called once from the module initialiser, so that a forked
/// child (a DataLoader worker) is recognised even if its first rayon call comes from it.
pub(crate) fn init() {
    MAIN_PID.get_or_init(std::process::id);
}
