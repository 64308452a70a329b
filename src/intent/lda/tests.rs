use super::*;

#[derive(Deserialize)]
struct Fixture {
    #[serde(rename = "X")]
    x: Vec<Vec<f64>>,
    y: Vec<usize>,
    #[serde(rename = "X_test")]
    x_test: Vec<Vec<f64>>,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    shrinkage: serde_json::Value,
    coef: Vec<Vec<f64>>,
    intercept: Vec<f64>,
    means: Vec<Vec<f64>>,
    priors: Vec<f64>,
    proba: Vec<Vec<f64>>,
    predict: Vec<usize>,
}

fn close(a: &[f64], b: &[f64], what: &str) -> f64 {
    assert_eq!(a.len(), b.len(), "{what}");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn matches_scikit_learn_to_1e_6_for_every_shrinkage() {
    let text = include_str!("../../../tests/fixtures/lda_sklearn.json");
    let f: Fixture = serde_json::from_str(text).unwrap();
    for case in &f.cases {
        let shrinkage = match &case.shrinkage {
            serde_json::Value::Null => Shrinkage::None,
            serde_json::Value::String(s) if s == "auto" => Shrinkage::Auto,
            v => Shrinkage::Fixed(v.as_f64().unwrap()),
        };
        let lda = Lda::fit(&f.x, &f.y, 3, shrinkage).unwrap();
        let label = format!("{shrinkage:?}");
        assert!(close(&lda.priors, &case.priors, &label) < 1e-12, "{label} priors");
        let means: Vec<f64> = case.means.concat();
        assert!(close(&lda.means, &means, &label) < 1e-9, "{label} means");
        let coef: Vec<f64> = case.coef.concat();
        let dc = close(&lda.coef, &coef, &label);
        let di = close(&lda.intercept, &case.intercept, &label);
        assert!(dc < 1e-6 && di < 1e-6, "{label}: coef off by {dc:e}, intercept by {di:e}");
        for (i, row) in f.x_test.iter().enumerate() {
            let dp = close(&lda.predict_proba(row), &case.proba[i], &label);
            assert!(dp < 1e-6, "{label}: probabilities of test row {i} off by {dp:e}");
            assert_eq!(lda.predict(row), case.predict[i], "{label}: row {i}");
        }
    }
}

#[test]
fn bad_training_data_is_a_clear_error() {
    let x = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
    assert_eq!(Lda::fit(&[], &[], 3, Shrinkage::None), Err(LdaError::Empty));
    assert_eq!(Lda::fit(&x, &[0, 1], 3, Shrinkage::None), Err(LdaError::MissingClass(2)));
    assert_eq!(Lda::fit(&x, &[0, 5], 3, Shrinkage::None), Err(LdaError::Label(5, 3)));
    let ragged = vec![vec![0.0, 1.0], vec![1.0]];
    assert_eq!(Lda::fit(&ragged, &[0, 1], 2, Shrinkage::None), Err(LdaError::Ragged { row: 1, got: 1, want: 2 }));
}

#[test]
fn a_constant_feature_does_not_break_training() {
    // A dead electrode: the covariance is singular; least squares still gives a usable model.
    let x: Vec<Vec<f64>> = (0..60).map(|i| vec![(i % 3) as f64 + 0.01 * (i as f64).sin(), 0.5]).collect();
    let y: Vec<usize> = (0..60).map(|i| i % 3).collect();
    let lda = Lda::fit(&x, &y, 3, Shrinkage::None).unwrap();
    assert!(lda.accuracy(&x, &y) > 0.95);
    assert!(lda.predict_proba(&x[0]).iter().all(|p| p.is_finite()));
}

#[test]
fn an_incremental_update_equals_a_refit_on_all_the_samples() {
    let text = include_str!("../../../tests/fixtures/lda_sklearn.json");
    let f: Fixture = serde_json::from_str(text).unwrap();
    // Fit on the even rows (every class is there), then add the odd rows one at a time.
    let (even, odd): (Vec<usize>, Vec<usize>) = (0..f.x.len()).partition(|i| i % 2 == 0);
    let pick = |idx: &[usize]| -> (Vec<Vec<f64>>, Vec<usize>) { idx.iter().map(|&i| (f.x[i].clone(), f.y[i])).unzip() };
    let (x0, y0) = pick(&even);
    for shrinkage in [Shrinkage::None, Shrinkage::Fixed(0.3)] {
        let mut lda = Lda::fit(&x0, &y0, 3, shrinkage).unwrap();
        for &i in &odd {
            lda.update(&f.x[i], f.y[i]).unwrap();
        }
        let refit = Lda::fit(&f.x, &f.y, 3, shrinkage).unwrap();
        let label = format!("{shrinkage:?}");
        assert!(close(&lda.means, &refit.means, &label) < 1e-9, "{label} means");
        assert!(close(&lda.priors, &refit.priors, &label) < 1e-12, "{label} priors");
        assert!(close(&lda.covariance, &refit.covariance, &label) < 1e-9, "{label} covariance");
        assert!(close(&lda.coef, &refit.coef, &label) < 1e-7, "{label} coef");
        assert!(close(&lda.intercept, &refit.intercept, &label) < 1e-7, "{label} intercept");
    }
    let mut auto = Lda::fit(&f.x, &f.y, 3, Shrinkage::Auto).unwrap();
    assert_eq!(auto.update(&f.x_test[0], 0), Err(LdaError::NotIncremental));
}

#[test]
fn new_priors_move_only_the_intercepts_by_the_log_ratio() {
    let text = include_str!("../../../tests/fixtures/lda_sklearn.json");
    let f: Fixture = serde_json::from_str(text).unwrap();
    let mut lda = Lda::fit(&f.x, &f.y, 3, Shrinkage::Fixed(0.3)).unwrap();
    let (before, coef) = (lda.intercept.clone(), lda.coef.clone());
    let old = lda.priors.clone();
    let new = [0.5, 0.25, 0.25];
    lda.set_priors(&new).unwrap();
    assert_eq!(lda.coef, coef);
    for k in 0..3 {
        assert!((lda.intercept[k] - before[k] - (new[k].ln() - old[k].ln())).abs() < 1e-12);
    }
    lda.set_priors(&old).unwrap();
    assert!(close(&lda.intercept, &before, "back") < 1e-12);
    assert_eq!(lda.set_priors(&[0.5, 0.5]), Err(LdaError::Priors(vec![0.5, 0.5], 3)));
    assert!(lda.set_priors(&[1.0, 0.0, 0.0]).is_err(), "a zero prior would never be predicted");
}
